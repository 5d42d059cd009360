//! A global planner in the manner of Nav2's NavFn (`nav2_navfn_planner::NavfnPlanner`, the
//! planner ROBOTIS's `turtlebot3_navigation2` runs for the Burger): the path Nav2's planner server
//! would hand its controller on a map of a scenario's static world. Moving obstacles are not on
//! the map (a map server's map has none); for a drawn scenario, plan on the episode's world
//! (`Env::world_scenario`).
//!
//! [`Planner::new`] builds the costmap once, [`Planner::plan`] then gives each path:
//! 1. the costmap: a [`Grid`] of `resolution` cells over the scenario's bounds (nothing beyond
//!    them is on the map). A cell whose centre is nearer than `lethal_distance` to a wall (a box)
//!    or a static cylinder is blocked (Nav2's inscribed and lethal cells, which NavFn never
//!    enters); every other cell costs its clearance `d`'s inflation cost
//!    `c = 252 exp(-cost_scaling_factor (d - lethal_distance))` for `d <= inflation_radius`, 0
//!    beyond (Nav2's `InflationLayer`), and a step weighs its length times
//!    `1 + cost_weight c` (NavFn's `COST_NEUTRAL + COST_FACTOR c` over `COST_NEUTRAL`), so the
//!    path keeps to the middle of doors and corridors;
//! 2. the potential: the least cost from the goal's cell to every cell
//!    ([`Grid::weighted_wavefront`], Dijkstra as NavFn with `use_astar: false`);
//! 3. the grid path: from the start's cell down the potential to the goal's, each step to the
//!    neighbour on the least-cost way, between the start and the goal themselves (a start on a
//!    blocked cell but clear of a collision, `start_clearance`, leaves it by its cheapest free
//!    neighbour, as NavFn clears the robot's cell);
//! 4. shortcuts: from each kept point, the path jumps to the farthest later point whose straight
//!    segment stays on free cells and costs no more than the grid steps it replaces (the grid's
//!    45-degree zigzags go, and no shortcut comes nearer to obstacles than the cost allows);
//! 5. poses at equal steps of about `spacing` along it, the first the start, the last the goal.
//!
//! Not NavFn's: its potential's interpolation and gradient descent (here Dijkstra over the grid's
//! 8 neighbours, then shortcuts); its goal `tolerance` (0.5 m in burger.yaml: a blocked goal is an
//! error here, [`PlanError::GoalBlocked`]); unknown space (the map is complete).

use crate::EnvParams;
use crate::grid::Grid;
use crate::scenario::{Motion, Scenario, wall_distance};

/// Clearance beyond the collision distance that a path keeps from walls and cylinders (m): a
/// point of the path is at most `resolution` (sqrt(2)/2 + 1/4), 0.048 m at 0.05 m cells, from a
/// free cell's centre (a shortcut is checked every half cell), so 0.05 keeps every point of the
/// path outside the collision distance.
pub const PLANNER_MARGIN: f32 = 0.05;

/// Inflation cost of a cell at the lethal distance (Nav2's `INSCRIBED_INFLATED_OBSTACLE - 1`).
const INSCRIBED_COST: f32 = 252.0;

/// The planner's parameters. Defaults from ROBOTIS's `turtlebot3_navigation2/param/jazzy/
/// burger.yaml` (`global_costmap` and its inflation layer) and NavFn unless said otherwise.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlannerParams {
    /// Side of a costmap cell (m). Default 0.05 (`resolution`).
    pub resolution: f32,
    /// A cell whose centre is nearer than this to a wall or a static cylinder is blocked (m).
    /// Default: the environment's collision distance + [`PLANNER_MARGIN`], 0.20 (burger.yaml's
    /// `robot_radius: 0.1` is the robot's disc; here the collision rule is
    /// `d_o < collision_distance`, 0.15).
    pub lethal_distance: f32,
    /// Beyond this clearance a cell costs nothing (m). Default 0.5 (`inflation_radius`).
    pub inflation_radius: f32,
    /// Decay of the inflation cost (1/m). Default 5.0 (`cost_scaling_factor`).
    pub cost_scaling_factor: f32,
    /// A step's weight per unit of inflation cost. Default 0.016: NavFn's `COST_FACTOR` 0.8 over
    /// its `COST_NEUTRAL` 50 (a free cell weighs 1, one at the lethal distance 5.03).
    pub cost_weight: f32,
    /// A start on a blocked cell is still planned from when the start is at least this far from
    /// every wall and static cylinder (m): its cell counts as free, as NavFn clears the robot's
    /// cell (`clearRobotCell`), so a robot that strayed inside the lethal distance gets a path
    /// out of it. Default: the environment's collision distance, 0.15 (nearer, the robot has
    /// collided).
    pub start_clearance: f32,
    /// Distance between consecutive poses of a path (m), made equal along it and at most this.
    /// Default 0.1: two cells (ours).
    pub spacing: f32,
}

impl PlannerParams {
    /// burger.yaml's global costmap and NavFn's costs for an environment with `params`.
    pub fn burger(params: &EnvParams) -> Self {
        Self {
            resolution: 0.05,
            lethal_distance: params.collision_distance + PLANNER_MARGIN,
            inflation_radius: 0.5,
            cost_scaling_factor: 5.0,
            cost_weight: 0.8 / 50.0,
            start_clearance: params.collision_distance,
            spacing: 0.1,
        }
    }

    /// The weight of a step through a cell at clearance `d` (m): 1 plus `cost_weight` times the
    /// inflation cost (infinite inside the lethal distance).
    pub fn weight(&self, d: f32) -> f32 {
        if d < self.lethal_distance {
            f32::INFINITY
        } else if d > self.inflation_radius {
            1.0
        } else {
            let cost =
                INSCRIBED_COST * (-self.cost_scaling_factor * (d - self.lethal_distance)).exp();
            1.0 + self.cost_weight * cost
        }
    }
}

impl Default for PlannerParams {
    fn default() -> Self {
        Self::burger(&EnvParams::default())
    }
}

/// Why no path was found.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum PlanError {
    /// The start is off the map or on a blocked cell nearer than `start_clearance` to an
    /// obstacle.
    #[error("start ({}, {}) is off the map or too close to an obstacle", start[0], start[1])]
    StartBlocked {
        /// The start (m).
        start: [f32; 2],
    },
    /// The goal is off the map or on a blocked cell.
    #[error("goal ({}, {}) is off the map or too close to an obstacle", goal[0], goal[1])]
    GoalBlocked {
        /// The goal (m).
        goal: [f32; 2],
    },
    /// No way over free cells joins the start to the goal.
    #[error("no free way from ({}, {}) to ({}, {})", start[0], start[1], goal[0], goal[1])]
    Unreachable {
        /// The start (m).
        start: [f32; 2],
        /// The goal (m).
        goal: [f32; 2],
    },
}

/// Least distance from `p` to the scenario's walls and static cylinders (m, negative inside one):
/// what the costmap's cells are blocked and weighted by.
pub fn static_clearance(scenario: &Scenario, p: [f32; 2]) -> f32 {
    let walls = scenario.walls.iter().map(|w| wall_distance(w, p));
    let fixed = scenario
        .obstacles
        .iter()
        .filter(|o| o.motion == Motion::Static)
        .map(|o| (p[0] - o.center[0]).hypot(p[1] - o.center[1]) - o.radius);
    walls.chain(fixed).fold(f32::INFINITY, f32::min)
}

/// The costmap of one scenario, planned on many times.
#[derive(Clone, Debug)]
pub struct Planner {
    params: PlannerParams,
    /// Blocked: the cell's centre is within the lethal distance.
    grid: Grid,
    /// The scenario's walls and static cylinders (its moving obstacles dropped).
    map: Scenario,
    /// Each cell's step weight (infinite where blocked).
    weight: Vec<f32>,
    /// The weight at the lethal distance, the most a free cell weighs.
    lethal_weight: f32,
}

impl Planner {
    /// The costmap of `scenario`'s walls and static cylinders.
    pub fn new(scenario: &Scenario, params: PlannerParams) -> Self {
        let (x0, y0, x1, y1) = scenario.bounds();
        let mut grid = Grid::covering([x0, y0], [x1, y1], params.resolution);
        let weight: Vec<f32> = (0..grid.blocked.len())
            .map(|k| params.weight(static_clearance(scenario, grid.centre(k))))
            .collect();
        for (blocked, w) in grid.blocked.iter_mut().zip(&weight) {
            *blocked = w.is_infinite();
        }
        Self {
            lethal_weight: params.weight(params.lethal_distance),
            params,
            grid,
            weight,
            map: Scenario {
                obstacles: scenario
                    .obstacles
                    .iter()
                    .filter(|o| o.motion == Motion::Static)
                    .cloned()
                    .collect(),
                ..scenario.clone()
            },
        }
    }

    /// The parameters.
    pub fn params(&self) -> &PlannerParams {
        &self.params
    }

    /// The costmap's grid (`blocked`: within the lethal distance).
    pub fn grid(&self) -> &Grid {
        &self.grid
    }

    /// Whether `p` is on the map and its cell free: where a path may start or end.
    pub fn is_free(&self, p: [f32; 2]) -> bool {
        self.free_cell(p).is_some()
    }

    /// The path from `start` to `goal` (m): poses about `spacing` apart, equally spaced along it,
    /// the first `start` and the last `goal`. A start on a blocked cell at least
    /// `start_clearance` from every obstacle leaves it by the cheapest free neighbour.
    pub fn plan(&self, start: [f32; 2], goal: [f32; 2]) -> Result<Vec<[f32; 2]>, PlanError> {
        let from = self
            .start_cell(start)
            .ok_or(PlanError::StartBlocked { start })?;
        let to = self
            .free_cell(goal)
            .ok_or(PlanError::GoalBlocked { goal })?;
        let mut potential = Vec::new();
        self.grid
            .weighted_wavefront([to], &self.weight, &mut potential);
        if self.grid.blocked[from] {
            // The wavefront never enters blocked cells: the start's potential through its
            // cheapest free neighbour.
            potential[from] = self
                .grid
                .neighbours(from)
                .filter(|&(n, _)| !self.grid.blocked[n])
                .map(|(n, step)| potential[n] + self.step_cost(from, n, step))
                .fold(f32::INFINITY, f32::min);
        }
        if potential[from].is_infinite() {
            return Err(PlanError::Unreachable { start, goal });
        }
        let mut points = vec![start];
        points.extend(
            self.descend(from, to, &potential)
                .map(|k| self.grid.centre(k)),
        );
        points.push(goal);
        let kept = self.shortcut(&points);
        Ok(resample(&kept, self.params.spacing))
    }

    /// The cell of `start` when it is on the map and the cell is free, or blocked but `start`
    /// at least `start_clearance` from every obstacle.
    fn start_cell(&self, start: [f32; 2]) -> Option<usize> {
        let k = self.on_map(start)?;
        let clear = || static_clearance(&self.map, start) >= self.params.start_clearance;
        (!self.grid.blocked[k] || clear()).then_some(k)
    }

    /// The cell of `p` when `p` is on the map and the cell is free.
    fn free_cell(&self, p: [f32; 2]) -> Option<usize> {
        self.on_map(p).filter(|&k| !self.grid.blocked[k])
    }

    /// The cell of `p` when `p` is on the map (within half a cell of the grid's outer centres).
    fn on_map(&self, p: [f32; 2]) -> Option<usize> {
        let g = &self.grid;
        let half = 0.5 * g.cell;
        let on_map = p.iter().all(|v| v.is_finite())
            && p[0] >= g.origin[0] - half
            && p[1] >= g.origin[1] - half
            && p[0] <= g.origin[0] + (g.nx as f32 - 0.5) * g.cell
            && p[1] <= g.origin[1] + (g.ny as f32 - 0.5) * g.cell;
        on_map.then(|| g.cell_of(p))
    }

    /// The cost of the step from cell `k` to its neighbour `n`, of length `step`, as the
    /// wavefront counts it (a blocked start cell weighing as the lethal distance does).
    fn step_cost(&self, k: usize, n: usize, step: f32) -> f32 {
        let w = |c: usize| self.weight[c].min(self.lethal_weight);
        step * 0.5 * (w(k) + w(n))
    }

    /// The cells from `from` to `to` down `potential`, both included.
    fn descend<'a>(
        &'a self,
        from: usize,
        to: usize,
        potential: &'a [f32],
    ) -> impl Iterator<Item = usize> + 'a {
        let mut next = Some(from);
        std::iter::from_fn(move || {
            let k = next?;
            next = (k != to)
                .then(|| {
                    self.grid
                        .neighbours(k)
                        .filter(|&(n, _)| !self.grid.blocked[n] && potential[n] < potential[k])
                        .map(|(n, step)| (n, potential[n] + self.step_cost(k, n, step)))
                        .min_by(|a, b| a.1.total_cmp(&b.1))
                        .map(|(n, _)| n)
                })
                .flatten();
            Some(k)
        })
    }

    /// The cost of the straight segment from `a` to `b` (its length times the weights of the
    /// cells under it, sampled every half cell), and whether every sample's cell is free.
    fn segment(&self, a: [f32; 2], b: [f32; 2]) -> (f32, bool) {
        let length = (b[0] - a[0]).hypot(b[1] - a[1]);
        let n = (length / (0.5 * self.grid.cell)).ceil().max(1.0) as usize;
        let at = |t: f32| [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])];
        let mut cost = 0.0;
        let mut free = !self.grid.blocked[self.grid.cell_of(a)];
        for i in 0..n {
            let mid = self.grid.cell_of(at((i as f32 + 0.5) / n as f32));
            let end = self.grid.cell_of(at((i + 1) as f32 / n as f32));
            free &= !self.grid.blocked[mid] && !self.grid.blocked[end];
            // A grid step between free cells may graze a blocked corner: it weighs as the
            // lethal distance does, not infinitely.
            cost += length / n as f32 * self.weight[mid].min(self.lethal_weight);
        }
        (cost, free)
    }

    /// `points` less those a cheaper straight segment on free cells can skip: from each kept
    /// point, the farthest later point reached through such a segment, the grid steps as the
    /// yardstick.
    fn shortcut(&self, points: &[[f32; 2]]) -> Vec<[f32; 2]> {
        let mut kept = vec![points[0]];
        let mut i = 0;
        while i + 1 < points.len() {
            let mut k = i + 1;
            let mut along = self.segment(points[i], points[k]).0;
            while k + 1 < points.len() {
                along += self.segment(points[k], points[k + 1]).0;
                let (direct, free) = self.segment(points[i], points[k + 1]);
                if !free || direct > along * (1.0 + 1e-5) {
                    break;
                }
                k += 1;
            }
            kept.push(points[k]);
            i = k;
        }
        kept
    }
}

/// Poses along the polyline `points` at equal steps of at most `spacing` (m), its ends included.
fn resample(points: &[[f32; 2]], spacing: f32) -> Vec<[f32; 2]> {
    let lengths: Vec<f32> = points
        .windows(2)
        .map(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]))
        .collect();
    let total: f32 = lengths.iter().sum();
    let steps = (total / spacing).ceil().max(1.0) as usize;
    let mut out = Vec::with_capacity(steps + 1);
    out.push(points[0]);
    let (mut segment, mut before) = (0, 0.0);
    for j in 1..steps {
        let s = total * j as f32 / steps as f32;
        while segment + 1 < lengths.len() && before + lengths[segment] < s {
            before += lengths[segment];
            segment += 1;
        }
        let (a, b) = (points[segment], points[segment + 1]);
        let t = ((s - before) / lengths[segment].max(f32::MIN_POSITIVE)).clamp(0.0, 1.0);
        out.push([a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]);
    }
    out.push(points[points.len() - 1]);
    out
}

/// The path from `start` to `goal` (m) in `scenario` with the default parameters
/// ([`Planner::plan`]; build a [`Planner`] to plan in one scenario many times).
pub fn plan(
    scenario: &Scenario,
    start: [f32; 2],
    goal: [f32; 2],
) -> Result<Vec<[f32; 2]>, PlanError> {
    Planner::new(scenario, PlannerParams::default()).plan(start, goal)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::{GoalRule, Obstacle, RobotStart, Wall};
    use policy_core::state::Pose;

    /// A square room of inner side `side` (m) centred on the origin, walls 0.15 m thick.
    fn room(side: f32) -> Scenario {
        let h = 0.5 * side + 0.075;
        let wall = |center: [f32; 2], yaw: f32| Wall {
            center,
            size: [side + 0.3, 0.15],
            yaw,
        };
        let q = core::f32::consts::FRAC_PI_2;
        Scenario {
            name: "room".into(),
            description: String::new(),
            robot: RobotStart {
                start: Pose {
                    x: 0.0,
                    y: 0.0,
                    yaw: 0.0,
                },
            },
            walls: vec![
                wall([0.0, h], 0.0),
                wall([0.0, -h], 0.0),
                wall([h, 0.0], q),
                wall([-h, 0.0], q),
            ],
            obstacles: Vec::new(),
            goals: GoalRule::List {
                x: vec![1.0, -1.0],
                y: vec![0.0, 0.0],
                first_index: 0,
            },
            completion_goals: 1,
            drawn: None,
            scan: None,
            drive: None,
        }
    }

    fn length(path: &[[f32; 2]]) -> f32 {
        path.windows(2)
            .map(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]))
            .sum()
    }

    #[test]
    fn an_open_path_is_straight_and_its_poses_a_tenth_of_a_metre_apart() {
        let (start, goal) = ([-2.0, -1.5], [2.2, 1.03]);
        let path = plan(&room(6.0), start, goal).unwrap();
        assert_eq!((path[0], *path.last().unwrap()), (start, goal));
        let straight = (goal[0] - start[0]).hypot(goal[1] - start[1]);
        assert!(
            length(&path) < 1.01 * straight,
            "{} vs {straight}",
            length(&path)
        );
        for w in path.windows(2) {
            let step = (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]);
            assert!((0.09..=0.1 + 1e-4).contains(&step), "{step}");
        }
        assert_eq!(path.len(), (straight / 0.1).ceil() as usize + 1);
    }

    #[test]
    fn the_path_goes_round_a_cylinder_at_a_distance_and_keeps_off_the_walls() {
        let mut s = room(4.0);
        s.obstacles.push(Obstacle {
            center: [0.0, 0.0],
            radius: 0.3,
            motion: Motion::Static,
        });
        let path = plan(&s, [-1.5, 0.05], [1.5, 0.0]).unwrap();
        let p = PlannerParams::default();
        let nearest = path
            .iter()
            .map(|&q| static_clearance(&s, q))
            .fold(f32::INFINITY, f32::min);
        assert!(nearest > p.lethal_distance - 0.05, "{nearest}");
        // The inflation cost pushes it past the lethal distance, towards the middle of the gap.
        let beside = path.iter().find(|q| q[0].abs() < 0.05).unwrap();
        assert!(
            beside[1].abs() > 0.3 + p.lethal_distance + 0.1,
            "{beside:?}"
        );
        assert!(length(&path) < 4.0, "{}", length(&path));
    }

    #[test]
    fn a_blocked_or_enclosed_goal_has_no_path() {
        let mut s = room(4.0);
        // A box, and a closed 1 m room of walls around (1, 1).
        s.walls.push(Wall {
            center: [-1.0, -1.0],
            size: [0.6, 0.6],
            yaw: 0.3,
        });
        for (center, yaw) in [
            ([1.0, 1.5], 0.0),
            ([1.0, 0.5], 0.0),
            ([0.5, 1.0], core::f32::consts::FRAC_PI_2),
            ([1.5, 1.0], core::f32::consts::FRAC_PI_2),
        ] {
            s.walls.push(Wall {
                center,
                size: [1.15, 0.15],
                yaw,
            });
        }
        let planner = Planner::new(&s, PlannerParams::default());
        let (start, inside_box, enclosed) = ([0.0, -1.5], [-1.0, -1.0], [1.0, 1.0]);
        assert!(planner.is_free(start) && planner.is_free(enclosed));
        assert_eq!(
            planner.plan(start, inside_box),
            Err(PlanError::GoalBlocked { goal: inside_box })
        );
        assert_eq!(
            planner.plan(inside_box, start),
            Err(PlanError::StartBlocked { start: inside_box })
        );
        assert_eq!(
            planner.plan(start, enclosed),
            Err(PlanError::Unreachable {
                start,
                goal: enclosed
            })
        );
        // Off the map, and too near a wall.
        for goal in [[9.0, 0.0], [f32::NAN, 0.0], [0.0, 1.9]] {
            assert!(matches!(
                planner.plan(start, goal),
                Err(PlanError::GoalBlocked { .. })
            ));
        }
        assert!(planner.plan(start, [0.0, 1.5]).is_ok());
    }

    #[test]
    fn a_start_inside_the_lethal_distance_but_clear_of_a_collision_leaves_it() {
        let planner = Planner::new(&room(4.0), PlannerParams::default());
        let goal = [0.0, -1.0];
        // 0.17 m from the north wall's face: a blocked cell, outside the collision distance.
        let start = [0.3, 1.83];
        assert!((static_clearance(&room(4.0), start) - 0.17).abs() < 1e-5);
        assert!(!planner.is_free(start));
        let path = planner.plan(start, goal).unwrap();
        assert_eq!((path[0], *path.last().unwrap()), (start, goal));
        assert!(path[1][1] < start[1] - 0.05, "{:?}", &path[..3]);
        assert!(path.iter().skip(2).all(|p| p[1] < 1.8 - 0.01), "{path:?}");
        // 0.1 m from it, the robot has collided: no path.
        let start = [0.3, 1.9];
        assert_eq!(
            planner.plan(start, goal),
            Err(PlanError::StartBlocked { start })
        );
    }

    #[test]
    fn the_weights_are_navfns_costs_of_the_inflation_layer() {
        let p = PlannerParams::default();
        assert_eq!(p.lethal_distance, 0.2);
        assert!(p.weight(0.19).is_infinite());
        assert!((p.weight(0.2) - (1.0 + 0.016 * 252.0)).abs() < 1e-5);
        let at = |d: f32| 1.0 + 0.016 * 252.0 * (-5.0f32 * (d - 0.2)).exp();
        assert!((p.weight(0.35) - at(0.35)).abs() < 1e-5);
        assert_eq!(p.weight(0.51), 1.0);
    }

    #[test]
    fn a_start_at_the_goal_is_a_path_of_two_poses() {
        let path = plan(&room(3.0), [0.3, 0.2], [0.3, 0.2]).unwrap();
        assert_eq!(path, vec![[0.3, 0.2], [0.3, 0.2]]);
        let path = plan(&room(3.0), [0.3, 0.2], [0.31, 0.24]).unwrap();
        assert_eq!(path, vec![[0.3, 0.2], [0.31, 0.24]]);
    }
}
