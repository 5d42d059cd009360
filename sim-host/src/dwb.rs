//! A dynamic window controller in the manner of Nav2's DWB (`dwb_core::DWBLocalPlanner`), the
//! local controller TurtleBot3 users run (ROBOTIS's `turtlebot3_navigation2`), on what a learner
//! sees: the 24 ranges of the 28-value state are its obstacles, and its costmap and path are made
//! from them each period, as Nav2's planner and costmap would from the scan alone. A scripted
//! rival of `sim-host baseline` (`crate::baseline::Controller::Dwb`).
//!
//! Each period ([`Dwb::command`]):
//! 0. the costmap: neighbouring returns closer than [`SEGMENT_JOIN`] are one surface (a segment
//!    between them; the 24 rays are 15 degrees apart, where Nav2's costmap has every beam), and a
//!    [`GRID_CELL`] grid over the robot, the goal and the returns blocks the cells within the
//!    lethal distance of a surface; the wavefront from the goal over the free cells is the
//!    goal's distance field, the steepest descent on it from the robot the path, and the
//!    wavefront from the path's cells the path's distance field (DWB's `MapGridCritic`s); with
//!    no free way to the goal, straight-line distances to the goal and to the line towards it;
//! 1. the dynamic window: the linear and angular speeds reachable from the last command within
//!    one control period under the acceleration limits, clipped to the [`Envelope`], sampled on a
//!    `vx_samples` x `vtheta_samples` grid (ends included);
//! 2. each sample is rolled out for `sim_time` in steps no longer than `linear_granularity` and
//!    `angular_granularity` (held constant: the simulator applies a command at once, and the
//!    window already keeps it within one period's acceleration of the last);
//! 3. a rollout that comes within `lethal_distance` of a scan surface at any step is illegal
//!    (DWB's BaseObstacle on an inscribed or lethal cell);
//! 4. the legal rollout with the lowest sum of the critics wins: BaseObstacle (the inflation cost
//!    `252 exp(-cost_scaling_factor (d - lethal))` at the rollout's end, zero beyond the
//!    inflation radius), GoalDist and GoalAlign (the distance from the end, and from the point
//!    `forward_point_distance` ahead of it, to the goal), PathDist and PathAlign (the same to the
//!    path), read off the fields (bilinear between cell centres, so that rollouts ending in one
//!    cell still differ), in costmap cells of `resolution` as DWB counts them, each times its
//!    scale. With every rollout illegal it takes the one whose nearest surface stays farthest
//!    (Nav2 would abort the goal and start its recovery behaviours).
//!
//! Left out: RotateToGoal (it acts within the goal checker's 0.25 m, and a goal here is reached
//! at 0.2 m and replaced) and Oscillation (a penalty on reversing the turn before the robot has
//! moved; not implemented, its effect here not measured). No recovery behaviours (Nav2's spin,
//! back-up, wait).

use policy_core::WheelCommand;
use policy_core::state::{IDX_GOAL_BEARING, IDX_GOAL_DISTANCE, N_RAYS, Pose};

use crate::grid::Grid;
use crate::{EnvParams, Observation, integrate_unicycle};

/// Neighbouring returns closer than this are one surface (m): a gap narrower than twice the
/// lethal distance is closed for the robot anyway.
pub const SEGMENT_JOIN: f32 = 0.5;

/// Cell of the costmap the distance fields are computed on (m); twice burger.yaml's 0.05 m, for
/// speed (the fields are interpolated, and lethal rollouts are checked against the surfaces
/// themselves, not the grid).
pub const GRID_CELL: f32 = 0.1;

/// What an unreachable cell's field reads (m).
const UNREACHABLE: f32 = 1000.0;

/// The speeds a dynamic window controller may command.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Envelope {
    /// The learner's: 0 to the action table's linear speed (0.15 m/s), turn rates within its
    /// largest (1.5 rad/s).
    Learner,
    /// The TurtleBot3 Burger's full one: 0 to 0.22 m/s, +-2.84 rad/s (ROBOTIS e-Manual, Burger
    /// specification). Reported beside the learner's envelope, not a target.
    Burger,
}

/// Default clearance beyond the collision distance that DWB keeps from scan points (m): its
/// lethal distance is `collision_distance + margin`. Of 0.02, 0.05, 0.10, 0.15 and 0.25 (20
/// episodes each of static, complex, dynamic-robotis and crowd, learner's envelope;
/// docs/results/baselines/dwb-margins.md), the one most often collision-free in complex and
/// crowd; static keeps 8.0 goals (8.25 at 0.02); no margin helps in dynamic-robotis.
pub const DWB_MARGIN: f32 = 0.10;

/// DWB's parameters. Defaults from ROBOTIS's `turtlebot3_navigation2/param/jazzy/burger.yaml`
/// (`controller_server.FollowPath` and the local costmap's inflation layer) unless said otherwise.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DwbParams {
    /// Slowest linear speed (m/s). Default 0 (`min_vel_x`).
    pub min_vel_x: f32,
    /// Fastest linear speed (m/s): the envelope's.
    pub max_vel_x: f32,
    /// Fastest turn either way (rad/s): the envelope's.
    pub max_vel_theta: f32,
    /// Linear acceleration (m/s^2). Default 3.0 (`acc_lim_x`).
    pub acc_lim_x: f32,
    /// Linear deceleration (m/s^2, positive). Default 2.5 (`decel_lim_x: -2.5`).
    pub decel_lim_x: f32,
    /// Angular acceleration and deceleration (rad/s^2). Default 3.2 (`acc_lim_theta`,
    /// `decel_lim_theta: -3.2`).
    pub acc_lim_theta: f32,
    /// Linear speed samples. Default 20 (`vx_samples`).
    pub vx_samples: u32,
    /// Angular speed samples. Default 40 (`vtheta_samples`).
    pub vtheta_samples: u32,
    /// Rollout length (s). Default 1.5 (`sim_time`).
    pub sim_time: f32,
    /// Longest step of a rollout along its path (m). Default 0.05 (`linear_granularity`).
    pub linear_granularity: f32,
    /// Largest turn of a rollout step (rad). Default 0.025 (`angular_granularity`).
    pub angular_granularity: f32,
    /// A scan point nearer than this to a rollout's step makes it illegal (m). Default:
    /// the environment's collision distance + [`DWB_MARGIN`] (burger.yaml's `robot_radius: 0.1`
    /// is the robot's disc; here the collision rule is `d_o < collision_distance`).
    pub lethal_distance: f32,
    /// Beyond `lethal_distance + inflation_radius` a point costs nothing (m). Default 0.5
    /// (`inflation_radius`).
    pub inflation_radius: f32,
    /// Decay of the inflation cost (1/m). Default 5.0 (`cost_scaling_factor`).
    pub cost_scaling_factor: f32,
    /// The costmap's cell (m), the unit of DWB's distance critics. Default 0.05 (`resolution`).
    pub resolution: f32,
    /// BaseObstacle's scale. Default 0.02.
    pub base_obstacle_scale: f32,
    /// GoalDist's scale. Default 24.
    pub goal_dist_scale: f32,
    /// GoalAlign's scale. Default 24.
    pub goal_align_scale: f32,
    /// PathDist's scale. Default 32.
    pub path_dist_scale: f32,
    /// PathAlign's scale. Default 32.
    pub path_align_scale: f32,
    /// How far ahead of a rollout's end GoalAlign and PathAlign look (m). Default 0.1
    /// (`forward_point_distance`).
    pub forward_point_distance: f32,
    /// One control period (s): the window's time. The environment's.
    pub control_period: f32,
}

impl DwbParams {
    /// `burger.yaml`'s controller in `envelope`, for an environment with `params`, keeping
    /// `margin` beyond its collision distance.
    pub fn burger(envelope: Envelope, params: &EnvParams, margin: f32) -> Self {
        let (max_vel_x, max_vel_theta) = match envelope {
            Envelope::Learner => (
                params.actions.linear,
                params
                    .actions
                    .angular
                    .iter()
                    .fold(0.0f32, |m, w| m.max(w.abs())),
            ),
            Envelope::Burger => (0.22, 2.84),
        };
        Self {
            min_vel_x: 0.0,
            max_vel_x,
            max_vel_theta,
            acc_lim_x: 3.0,
            decel_lim_x: 2.5,
            acc_lim_theta: 3.2,
            vx_samples: 20,
            vtheta_samples: 40,
            sim_time: 1.5,
            linear_granularity: 0.05,
            angular_granularity: 0.025,
            lethal_distance: params.collision_distance + margin,
            inflation_radius: 0.5,
            cost_scaling_factor: 5.0,
            resolution: 0.05,
            base_obstacle_scale: 0.02,
            goal_dist_scale: 24.0,
            goal_align_scale: 24.0,
            path_dist_scale: 32.0,
            path_align_scale: 32.0,
            forward_point_distance: 0.1,
            control_period: params.control_period,
        }
    }
}

/// The controller: its parameters and the twist it commanded last.
#[derive(Clone, Debug)]
pub struct Dwb {
    params: DwbParams,
    /// (v, omega) of the last command, as the wheels' saturation left it.
    last: (f32, f32),
}

/// Distance from `p` to the segment from `a` to `b`.
fn segment_distance(p: (f32, f32), a: (f32, f32), b: (f32, f32)) -> f32 {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let len2 = dx * dx + dy * dy;
    let t = if len2 > 0.0 {
        (((p.0 - a.0) * dx + (p.1 - a.1) * dy) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p.0 - a.0 - t * dx).hypot(p.1 - a.1 - t * dy)
}

/// `n` values from `lo` to `hi`, ends included (one value, `lo`, for `n` < 2 or an empty range).
fn samples(lo: f32, hi: f32, n: u32) -> impl Iterator<Item = f32> {
    let steps = if n < 2 || hi <= lo { 1 } else { n };
    (0..steps).map(move |k| {
        if steps == 1 {
            lo
        } else {
            lo + (hi - lo) * k as f32 / (steps - 1) as f32
        }
    })
}

/// A surface the scan saw: the segment between two neighbouring returns, or one return twice
/// (robot frame, m).
type Surface = ((f32, f32), (f32, f32));

/// One period's costmap (robot frame): the surfaces, the grid and the two distance fields.
struct Costmap {
    /// The scan's surfaces: segments between neighbouring returns, or single returns.
    surfaces: Vec<Surface>,
    grid: Grid,
    /// Distance to the goal over the free cells (m; empty: no free way, straight lines instead).
    goal_field: Vec<f32>,
    /// Distance to the path over the free cells (m).
    path_field: Vec<f32>,
    goal: (f32, f32),
}

impl Costmap {
    fn new(state: &[f32], range_max: f32, goal: (f32, f32), lethal: f32) -> Self {
        let point = |i: usize| {
            let a = i as f32 * core::f32::consts::TAU / N_RAYS as f32;
            (state[i] * a.cos(), state[i] * a.sin())
        };
        let hit = |i: usize| state[i] < range_max;
        let mut surfaces = Vec::with_capacity(2 * N_RAYS);
        for i in (0..N_RAYS).filter(|&i| hit(i)) {
            let j = (i + 1) % N_RAYS;
            let (p, q) = (point(i), point(j));
            if hit(j) && (p.0 - q.0).hypot(p.1 - q.1) < SEGMENT_JOIN {
                surfaces.push((p, q));
            } else {
                surfaces.push((p, p));
            }
        }
        let (mut lo, mut hi) = (
            [goal.0.min(0.0), goal.1.min(0.0)],
            [goal.0.max(0.0), goal.1.max(0.0)],
        );
        for &(p, _) in &surfaces {
            lo = [lo[0].min(p.0), lo[1].min(p.1)];
            hi = [hi[0].max(p.0), hi[1].max(p.1)];
        }
        let pad = lethal + 2.0 * GRID_CELL;
        let mut grid = Grid::covering(
            [lo[0] - pad, lo[1] - pad],
            [hi[0] + pad, hi[1] + pad],
            GRID_CELL,
        );
        for k in 0..grid.blocked.len() {
            let c = grid.centre(k);
            grid.blocked[k] = surfaces
                .iter()
                .any(|&(a, b)| segment_distance((c[0], c[1]), a, b) < lethal);
        }
        let (start, end) = (grid.cell_of([0.0, 0.0]), grid.cell_of([goal.0, goal.1]));
        // The robot is where it is, and a goal is reachable by the environment's rules.
        grid.blocked[start] = false;
        grid.blocked[end] = false;
        let mut goal_field = Vec::new();
        grid.wavefront([end], &mut goal_field);
        let mut path_field = Vec::new();
        if goal_field[start].is_finite() {
            let mut path = vec![start];
            let mut k = start;
            while k != end {
                let next = grid
                    .neighbours(k)
                    .min_by(|a, b| goal_field[a.0].total_cmp(&goal_field[b.0]))
                    .map(|n| n.0);
                match next {
                    Some(n) if goal_field[n] < goal_field[k] => k = n,
                    _ => break,
                }
                path.push(k);
            }
            grid.wavefront(path, &mut path_field);
        } else {
            goal_field.clear();
        }
        Self {
            surfaces,
            grid,
            goal_field,
            path_field,
            goal,
        }
    }

    /// `field` at `p`, bilinear between the four nearest cell centres.
    fn sample(&self, field: &[f32], p: (f32, f32)) -> f32 {
        let g = &self.grid;
        let fx = ((p.0 - g.origin[0]) / g.cell).clamp(0.0, (g.nx - 1) as f32);
        let fy = ((p.1 - g.origin[1]) / g.cell).clamp(0.0, (g.ny - 1) as f32);
        let (i0, j0) = (fx.floor() as usize, fy.floor() as usize);
        let (i1, j1) = ((i0 + 1).min(g.nx - 1), (j0 + 1).min(g.ny - 1));
        let (tx, ty) = (fx - i0 as f32, fy - j0 as f32);
        let at = |i: usize, j: usize| {
            let d = field[j * g.nx + i];
            if d.is_finite() { d } else { UNREACHABLE }
        };
        (1.0 - ty) * ((1.0 - tx) * at(i0, j0) + tx * at(i1, j0))
            + ty * ((1.0 - tx) * at(i0, j1) + tx * at(i1, j1))
    }

    /// Distance from `p` to the goal (m).
    fn to_goal(&self, p: (f32, f32)) -> f32 {
        if self.goal_field.is_empty() {
            (p.0 - self.goal.0).hypot(p.1 - self.goal.1)
        } else {
            self.sample(&self.goal_field, p)
        }
    }

    /// Distance from `p` to the path (m).
    fn to_path(&self, p: (f32, f32)) -> f32 {
        if self.goal_field.is_empty() {
            segment_distance(p, (0.0, 0.0), self.goal)
        } else {
            self.sample(&self.path_field, p)
        }
    }
}

impl Dwb {
    /// A controller at rest.
    pub fn new(params: DwbParams) -> Self {
        Self {
            params,
            last: (0.0, 0.0),
        }
    }

    /// A new episode: the robot is at rest.
    pub fn reset(&mut self) {
        self.last = (0.0, 0.0);
    }

    /// Rolls `(v, w)` out from the robot's pose: the nearest surface over its steps (stopping
    /// at the first lethal one: `short_circuit_trajectory_evaluation`) and its critics' sum.
    fn roll_out(&self, v: f32, w: f32, map: &Costmap, near: &[Surface]) -> (f32, f32) {
        let p = &self.params;
        let steps = ((v.abs() * p.sim_time / p.linear_granularity).ceil())
            .max((w.abs() * p.sim_time / p.angular_granularity).ceil())
            .max(1.0) as u32;
        let dt = p.sim_time / steps as f32;
        let mut pose = Pose {
            x: 0.0,
            y: 0.0,
            yaw: 0.0,
        };
        let nearest = |pose: &Pose| {
            near.iter()
                .map(|&(a, b)| segment_distance((pose.x, pose.y), a, b))
                .fold(f32::INFINITY, f32::min)
        };
        let mut clearance = f32::INFINITY;
        let mut end_clearance = f32::INFINITY;
        for _ in 0..steps {
            pose = integrate_unicycle(pose, v, w, dt);
            end_clearance = nearest(&pose);
            clearance = clearance.min(end_clearance);
            if clearance < p.lethal_distance {
                return (clearance, f32::INFINITY);
            }
        }
        let end = (pose.x, pose.y);
        let ahead = (
            pose.x + p.forward_point_distance * pose.yaw.cos(),
            pose.y + p.forward_point_distance * pose.yaw.sin(),
        );
        // The inflation layer's cost at the end (the critic scores the last pose).
        let over = end_clearance.min(
            map.surfaces
                .iter()
                .map(|&(a, b)| segment_distance(end, a, b))
                .fold(f32::INFINITY, f32::min),
        ) - p.lethal_distance;
        let obstacle = if over >= p.inflation_radius {
            0.0
        } else {
            252.0 * (-p.cost_scaling_factor * over.max(0.0)).exp()
        };
        let cells = |d: f32| d / p.resolution;
        let cost = p.base_obstacle_scale * obstacle
            + p.goal_dist_scale * cells(map.to_goal(end))
            + p.goal_align_scale * cells(map.to_goal(ahead))
            + p.path_dist_scale * cells(map.to_path(end))
            + p.path_align_scale * cells(map.to_path(ahead));
        (clearance, cost)
    }

    /// The wheel command for one observation (module docs); remembers it for the next window.
    pub fn command(&mut self, env: &EnvParams, obs: &Observation) -> WheelCommand {
        let p = self.params;
        let s = &obs.state;
        let (d, b) = (s[IDX_GOAL_DISTANCE], s[IDX_GOAL_BEARING]);
        let goal = (d * b.cos(), d * b.sin());
        let map = Costmap::new(s, env.lidar.range_max, goal, p.lethal_distance);
        // Only surfaces a rollout can come within the lethal distance of.
        let reach = p.max_vel_x.max(p.min_vel_x.abs()) * p.sim_time + p.lethal_distance;
        let near: Vec<_> = map
            .surfaces
            .iter()
            .copied()
            .filter(|&(a, b)| segment_distance((0.0, 0.0), a, b) <= reach)
            .collect();
        let dt = p.control_period;
        let (v0, w0) = self.last;
        let v_lo = (v0 - p.decel_lim_x * dt).max(p.min_vel_x);
        let v_hi = (v0 + p.acc_lim_x * dt).min(p.max_vel_x);
        let w_lo = (w0 - p.acc_lim_theta * dt).max(-p.max_vel_theta);
        let w_hi = (w0 + p.acc_lim_theta * dt).min(p.max_vel_theta);
        // (legal, clearance, cost, v, w) of the best rollout so far.
        let mut best: Option<(bool, f32, f32, f32, f32)> = None;
        for v in samples(v_lo, v_hi.max(v_lo), p.vx_samples) {
            for w in samples(w_lo, w_hi.max(w_lo), p.vtheta_samples) {
                let (clearance, cost) = self.roll_out(v, w, &map, &near);
                let legal = clearance >= p.lethal_distance;
                let better = match best {
                    None => true,
                    Some((b_legal, b_clear, b_cost, ..)) => match (legal, b_legal) {
                        (true, false) => true,
                        (false, true) => false,
                        (true, true) => cost < b_cost,
                        (false, false) => clearance > b_clear,
                    },
                };
                if better {
                    best = Some((legal, clearance, cost, v, w));
                }
            }
        }
        let (v, w) = best.map_or((0.0, 0.0), |b| (b.3, b.4));
        let wheels = env.robot.wheels(v, w);
        self.last = env.robot.twist(wheels);
        wheels
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn samples_include_both_ends() {
        let v: Vec<f32> = samples(0.0, 0.15, 4).collect();
        assert_eq!(v.len(), 4);
        assert_eq!((v[0], v[3]), (0.0, 0.15));
        assert_eq!(samples(0.1, 0.1, 20).collect::<Vec<_>>(), vec![0.1]);
    }

    #[test]
    fn segment_distance_is_to_the_nearest_point_of_the_segment() {
        let o = (0.0, 0.0);
        assert!((segment_distance((1.0, 1.0), o, (2.0, 0.0)) - 1.0).abs() < 1e-6);
        assert!((segment_distance((3.0, 0.0), o, (2.0, 0.0)) - 1.0).abs() < 1e-6);
        assert!((segment_distance((-1.0, 0.0), o, (2.0, 0.0)) - 1.0).abs() < 1e-6);
        assert!((segment_distance((1.0, 1.0), o, o) - core::f32::consts::SQRT_2).abs() < 1e-6);
    }

    #[test]
    fn the_path_goes_around_a_wall_between_the_robot_and_the_goal() {
        // A wall 1 m ahead, 1.2 m wide (returns of rays 23, 0, 1), the goal 2 m ahead.
        let mut state = [3.5f32; N_RAYS + 4];
        for (i, r) in [
            (23, 1.0 / 15f32.to_radians().cos()),
            (0, 1.0),
            (1, 1.0 / 15f32.to_radians().cos()),
        ] {
            state[i] = r;
        }
        let map = Costmap::new(&state, 3.5, (2.0, 0.0), 0.2);
        assert!(
            !map.goal_field.is_empty(),
            "the goal is reachable around the wall"
        );
        // Around the wall: longer than the straight 2 m, and the straight line is off the path.
        let from_robot = map.to_goal((0.0, 0.0));
        assert!(from_robot > 2.2, "{from_robot}");
        assert!(map.to_path((1.0, 0.0)) > 0.1);
    }
}
