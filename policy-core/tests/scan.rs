//! Sector pooling against a brute-force reference in f64: for any beam count, start angle and
//! direction, each state ray reads the smallest cleaned range of the beams whose direction is
//! within half a sector of the ray (up to beams that sit on a sector's edge within float error).

use policy_core::state::{LidarLimits, N_RAYS};
use policy_core::{ScanGeometry, pool_sectors};
use proptest::prelude::*;

/// The angular distance (rad, f64) of `angle` to ray `i`'s direction, in [-pi, pi).
fn off_ray(angle: f64, i: usize) -> f64 {
    let ray = i as f64 * std::f64::consts::TAU / N_RAYS as f64;
    (angle - ray + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
}

fn range() -> impl Strategy<Value = f32> {
    prop_oneof![
        8 => 0.0f32..4.0,
        1 => Just(f32::NAN),
        1 => Just(f32::INFINITY),
        1 => Just(0.0f32),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    #[test]
    fn each_ray_is_the_minimum_of_its_sectors_beams(
        beams in prop::collection::vec(range(), 48..=720),
        angle_min in -7.0f32..7.0,
        clockwise in any::<bool>(),
    ) {
        let n = beams.len();
        let step = std::f32::consts::TAU / n as f32;
        let geometry = ScanGeometry {
            angle_min,
            angle_increment: if clockwise { -step } else { step },
        };
        let limits = LidarLimits::default();
        let pooled = pool_sectors(&beams, geometry, &limits).unwrap();
        let half = std::f64::consts::PI / N_RAYS as f64;
        for (i, &got) in pooled.iter().enumerate() {
            let mut inside = f32::INFINITY;
            let mut edge = f32::INFINITY;
            for (k, &b) in beams.iter().enumerate() {
                let angle = f64::from(angle_min) + k as f64 * f64::from(geometry.angle_increment);
                let d = off_ray(angle, i);
                let cleaned = limits.clean(b);
                if d.abs() < half - 1e-4 {
                    inside = inside.min(cleaned);
                } else if d.abs() < half + 1e-4 {
                    edge = edge.min(cleaned);
                }
            }
            // A beam on the edge may fall on either side; every beam inside must count.
            prop_assert!(got <= inside, "ray {i}: {got} above the sector's minimum {inside}");
            prop_assert!(got >= inside.min(edge), "ray {i}: {got} below every beam of its sector");
        }
    }
}
