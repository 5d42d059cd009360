//! The motion of everything but the robot: an earlier scan carried into the present frame by
//! odometry, and what each ray reads now against it (`docs/SPEC.md` section 24; the input of
//! [`crate::StateLayout::Motion`]).
//!
//! The earlier scan's rays are points in its robot frame (ray `i` at `i * 15` degrees, its
//! cleaned range); each is moved into the present frame by the pose change, so the robot's own
//! translation and turn leave a static world where it was. Neighbouring points on one surface
//! (ranges within [`JOIN_RATIO`] of each other) are joined by a segment, and a present ray that
//! crosses a segment is predicted by where it crosses (exact for a wall, a chord for a cylinder).
//! A point on no segment (a thin obstacle one ray saw) predicts the present ray that points
//! within [`LONE_POINT_TOLERANCE`] of it. Where the geometry cannot say what a ray should read,
//! it predicts nothing (NaN): the ray crosses no segment (a surface that came into view), or
//! crosses one within [`EDGE_MARGIN`] of an obstacle's edge (a ray there may pass beside it), or
//! meets it more obliquely than [`MIN_INCIDENCE_SIN`] (a grazing wall, where 15 degrees of ray
//! spacing is metres of range).
//!
//! Measured before any training (`cargo run --release -p sim-host --example motion_signal`,
//! random actions, docs/SPEC.md section 24): each of these rules removes some of the robot's
//! own motion from a static world, and together they take the mean |change| per ray and period
//! over 4 periods from 0.033 m (the earlier scan merely moved) to 0.007 m, while cylinders and
//! walkers keep theirs.
//!
//! Fixed memory, no allocation: 24 points, 24 segments and a sign test per ray and segment.

use crate::frame::{N_RAYS, Pose, RAY_STEP, wrap_angle};

/// Two neighbouring points of the earlier scan are one surface when the farther range is at most
/// this many times the nearer: a wall up to 45 degrees from the rays (ranges `h / cos a` 15
/// degrees apart: 1.31 at 45 degrees) or a cylinder's near side; a ray that passes an obstacle's
/// edge onto the wall behind reads farther by more.
pub const JOIN_RATIO: f32 = 1.5;
/// A point on no segment predicts a present ray within this angle (rad, 2 degrees) of it: a
/// cylinder of 0.15 m radius at 2 m spans +-4.3 degrees, so a ray within 2 degrees of where one
/// ray saw it still hits it.
pub const LONE_POINT_TOLERANCE: f32 = 2.0 * core::f32::consts::PI / 180.0;
/// A crossing within this fraction of a segment's length of an obstacle's edge (a segment end
/// that no other segment continues) predicts nothing.
pub const EDGE_MARGIN: f32 = 0.3;
/// A crossing where the ray meets the segment at less than 30 degrees (sine 0.5) predicts
/// nothing.
pub const MIN_INCIDENCE_SIN: f32 = 0.5;

/// The ranges the present rays would read at `now` if nothing but the robot had moved since
/// `then`, when the cleaned ranges `then_ranges` were read; NaN where the module's rules predict
/// nothing. A ray at `range_max` or beyond is no return and predicts nothing.
pub fn predict_ranges(
    then_ranges: &[f32; N_RAYS],
    then: Pose,
    now: Pose,
    range_max: f32,
) -> [f32; N_RAYS] {
    // The earlier frame in the present one: rotation by the yaw change, then the offset of the
    // earlier position seen from the present pose.
    let turn = wrap_angle(then.yaw - now.yaw);
    let (sin_t, cos_t) = (libm::sinf(turn), libm::cosf(turn));
    let (sin_n, cos_n) = (libm::sinf(now.yaw), libm::cosf(now.yaw));
    let (dx, dy) = (then.x - now.x, then.y - now.y);
    let (ox, oy) = (cos_n * dx + sin_n * dy, -sin_n * dx + cos_n * dy);

    let mut points = [(0.0f32, 0.0f32); N_RAYS];
    let mut valid = [false; N_RAYS];
    for i in 0..N_RAYS {
        let r = then_ranges[i];
        if !(r > 0.0 && r < range_max) {
            continue;
        }
        let (s, c) = RAY_SINCOS[i];
        let (x, y) = (r * c, r * s);
        points[i] = (cos_t * x - sin_t * y + ox, sin_t * x + cos_t * y + oy);
        valid[i] = true;
    }
    // Segment i joins point i to point i + 1.
    let joined: [bool; N_RAYS] = core::array::from_fn(|i| {
        let j = (i + 1) % N_RAYS;
        let (a, b) = (then_ranges[i], then_ranges[j]);
        valid[i] && valid[j] && a.max(b) <= JOIN_RATIO * a.min(b)
    });

    let mut predicted = [f32::NAN; N_RAYS];
    for (ray, p) in predicted.iter_mut().enumerate() {
        let (uy, ux) = RAY_SINCOS[ray];
        // The nearest crossing, and whether it may be trusted.
        let mut nearest = f32::INFINITY;
        let mut trusted = false;
        for i in (0..N_RAYS).filter(|&i| joined[i]) {
            let (a, b) = (points[i], points[(i + 1) % N_RAYS]);
            // The ray t * u crosses a + s (b - a), s in [0, 1], t > 0: a and b on either side.
            let side_a = ux * a.1 - uy * a.0;
            let side_b = ux * b.1 - uy * b.0;
            if side_a * side_b > 0.0 {
                continue;
            }
            let (ex, ey) = (b.0 - a.0, b.1 - a.1);
            let denominator = ux * ey - uy * ex;
            if denominator == 0.0 {
                continue;
            }
            let t = (a.0 * ey - a.1 * ex) / denominator;
            if !(t > 0.0 && t < nearest) {
                continue;
            }
            nearest = t;
            // |u x e| = |e| sin(incidence); s from a's side over the whole width.
            let length2 = ex * ex + ey * ey;
            let grazing =
                denominator * denominator < MIN_INCIDENCE_SIN * MIN_INCIDENCE_SIN * length2;
            let s = side_a / (side_a - side_b);
            let edge_before = !joined[(i + N_RAYS - 1) % N_RAYS] && s < EDGE_MARGIN;
            let edge_after = !joined[(i + 1) % N_RAYS] && s > 1.0 - EDGE_MARGIN;
            trusted = !(grazing || edge_before || edge_after);
        }
        if trusted {
            *p = nearest;
        }
    }
    // Points on no segment: the thin obstacles a single ray saw.
    for i in 0..N_RAYS {
        if !valid[i] || joined[i] || joined[(i + N_RAYS - 1) % N_RAYS] {
            continue;
        }
        let (x, y) = points[i];
        let angle = libm::atan2f(y, x);
        let nearest_ray = libm::roundf(angle / RAY_STEP);
        if libm::fabsf(angle - nearest_ray * RAY_STEP) > LONE_POINT_TOLERANCE {
            continue;
        }
        let ray = (nearest_ray as i32).rem_euclid(N_RAYS as i32) as usize;
        let range = libm::sqrtf(x * x + y * y);
        if predicted[ray].is_nan() || range < predicted[ray] {
            predicted[ray] = range;
        }
    }
    predicted
}

/// `(sin, cos)` of each ray's angle, `i * 15` degrees, from a table of sin(15 k degrees) (exact
/// at the axes, so ray 0 points along +x exactly).
const RAY_SINCOS: [(f32, f32); N_RAYS] = {
    const S: [f32; 7] = [
        0.0,
        0.258_819_04,
        0.5,
        core::f32::consts::FRAC_1_SQRT_2,
        0.866_025_4,
        0.965_925_8,
        1.0,
    ];
    let mut table = [(0.0, 0.0); N_RAYS];
    let mut i = 0;
    while i < N_RAYS {
        let (s, c) = (S[i % 6], S[6 - i % 6]);
        table[i] = match i / 6 {
            0 => (s, c),
            1 => (c, -s),
            2 => (-s, -c),
            _ => (-c, s),
        };
        i += 1;
    }
    table
};

#[cfg(test)]
mod tests {
    use super::*;
    use crate::state::{LidarLimits, assemble_state};

    #[test]
    fn ray_table_is_sin_and_cos() {
        for (i, &(s, c)) in RAY_SINCOS.iter().enumerate() {
            let a = i as f64 * core::f64::consts::TAU / 24.0;
            assert!((f64::from(s) - a.sin()).abs() < 1e-7, "{i}");
            assert!((f64::from(c) - a.cos()).abs() < 1e-7, "{i}");
        }
    }

    /// The 24 ranges from `at` in a square room of half-width `half` centred on the origin.
    fn room(at: Pose, half: f32) -> [f32; N_RAYS] {
        core::array::from_fn(|i| {
            let a = at.yaw + i as f32 * RAY_STEP;
            let (ux, uy) = (libm::cosf(a), libm::sinf(a));
            let tx = if ux > 0.0 {
                (half - at.x) / ux
            } else {
                (-half - at.x) / ux
            };
            let ty = if uy > 0.0 {
                (half - at.y) / uy
            } else {
                (-half - at.y) / uy
            };
            tx.min(ty)
        })
    }

    #[test]
    fn a_static_room_is_predicted_along_its_walls_and_cut_at_its_corners() {
        let then = Pose {
            x: 0.1,
            y: -0.2,
            yaw: 0.3,
        };
        let now = Pose {
            x: 0.25,
            y: -0.1,
            yaw: 0.5,
        };
        let ranges = assemble_state(&room(then, 1.2), then, (0.0, 0.0), &LidarLimits::LDS01);
        let then_ranges: [f32; N_RAYS] = ranges[..N_RAYS].try_into().unwrap();
        let predicted = predict_ranges(&then_ranges, then, now, 3.5);
        let truth = room(now, 1.2);
        let known = predicted.iter().filter(|p| !p.is_nan()).count();
        assert!(known >= 20, "{predicted:?}");
        // Exact along the walls; a ray into a corner crosses the chord between the two walls'
        // points, up to 0.15 m short of it (the largest static error of the prediction).
        let mut corners = 0;
        for (p, t) in predicted.iter().zip(&truth) {
            if (p - t).abs() > 2e-3 {
                corners += 1;
                assert!(*p < *t && t - p < 0.15, "{predicted:?} {truth:?}");
            }
        }
        assert!(corners <= 4, "{predicted:?} {truth:?}");
    }

    #[test]
    fn a_thin_obstacle_moves_with_the_frame_and_no_return_predicts_nothing() {
        // Nothing but one return, 1 m ahead; the robot then turns 15 degrees left and moves
        // 0.1 m towards it: it is now 0.9 m away on ray 23.
        let mut then_ranges = [3.5f32; N_RAYS];
        then_ranges[0] = 1.0;
        let then = Pose::default();
        let now = Pose {
            x: 0.1,
            y: 0.0,
            yaw: RAY_STEP,
        };
        let predicted = predict_ranges(&then_ranges, then, now, 3.5);
        assert!((predicted[23] - 0.9).abs() < 1e-5, "{predicted:?}");
        assert!(
            predicted
                .iter()
                .enumerate()
                .all(|(i, p)| i == 23 || p.is_nan())
        );
        // A point 3 degrees off every present ray predicts nothing.
        let off = Pose {
            yaw: 3.0f32.to_radians(),
            ..Pose::default()
        };
        assert!(
            predict_ranges(&then_ranges, then, off, 3.5)
                .iter()
                .all(|p| p.is_nan())
        );
    }
}
