//! Scripted controllers that bound what a learner can reach in a scenario (the figures a learned
//! policy is measured against, `docs/results/baselines/`), run through the same episodes and
//! figures as a learned policy's greedy evaluation (`trainer-host eval`: evaluation seeds
//! [`eval_episode_seed`], [`RolloutStats`]).
//!
//! - [`Controller::Circle`]: action 4 forever. Collision-free almost everywhere, no goal: the
//!   policy that the paper's success rate alone would call perfect.
//! - [`Controller::Reactive`]: sees only the 28-value state a learner sees (24 cleaned ranges, goal
//!   distance and bearing). Each period it follows every action's arc for [`REACTIVE_LOOKAHEAD`]
//!   periods against the scan's points, keeps the arcs that stay clear, and takes the one that
//!   ends nearest the goal; with none clear, the one that stays clearest.
//! - [`Controller::Oracle`]: may read the world's true state: walls, the obstacles' positions and
//!   velocities and the orbits' future positions ([`World::predict_obstacle`]; a random walker is
//!   extrapolated at its current velocity). Each period it enumerates the plans of
//!   [`PLAN_SEGMENTS`] (four held actions, 625 plans over 6 s), drops those that come within
//!   `collision_distance + margin` of a predicted obstacle or a wall at the end of any period (the
//!   times the simulator checks), and takes the first action of the plan that reaches the goal
//!   soonest, else of the one that ends nearest it along a grid distance field around the walls
//!   and fixed cylinders (so that inner walls do not trap it). With no safe plan it takes the one
//!   that stays safe longest. `position_error` adds Gaussian noise (sd, m, per axis, per period) to
//!   the obstacle positions it knows, from its own generator: the world's draws are untouched.
//!   `spread` widens the berth it keeps from the movers that neither follow a known path nor give
//!   way ([`unforeseeable`]) along each plan, in proportion to their speed.
//!   With [`Futures::Simulated`] it also knows the random walkers' future turns and bounces (it
//!   steps a copy of the environment): the bound of a world whose walkers cannot be predicted.
//!   Under command latency it knows the commands it has sent that the wheels have not yet
//!   followed ([`Env::pending_commands`]): its plans start where those leave the robot, that many
//!   periods on (planning as if each command acted at once kept 46% of `static`'s episodes
//!   collision-free at one period).
//!
//! - [`Controller::Dwb`]: a dynamic window controller in the manner of Nav2's DWB, the local
//!   controller of ROBOTIS's `turtlebot3_navigation2` ([`DwbParams`]: its `burger.yaml`), on the
//!   learner's 28 values alone (`crate::dwb`: a costmap and a path made from the 24 returns each
//!   period, rollouts of the speeds reachable within one period, DWB's critics). Two envelopes
//!   ([`Envelope`]): the learner's speeds, and the Burger's full ones (reported, not a target).
//!
//! Every scripted controller is deterministic per seed, and none panics on any builtin (tested).

use policy_core::state::{IDX_GOAL_BEARING, IDX_GOAL_DISTANCE, N_RAYS, Pose};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

pub use crate::dwb::{DWB_MARGIN, Dwb, DwbParams, Envelope};
use crate::grid::Grid;
use crate::planner::static_clearance;
use crate::rollout::{
    Command, EpisodeStats, Event, Figures, RolloutStats, eval_episode_seed,
    run_episode_seeing_world,
};
use crate::scenario::{Motion, Scenario};
use crate::sensor::gaussian_pair;
use crate::world::World;
use crate::{DriveModel, Env, EnvParams, Observation, ScanModel, integrate_unicycle};

/// Periods the reactive controller follows each action's arc (1 s).
pub const REACTIVE_LOOKAHEAD: u32 = 5;

/// Default clearance beyond the collision distance that the reactive controller keeps from scan
/// points (m): of 0.02, 0.05, 0.10, 0.15, 0.25 (30 episodes each), the smallest that is
/// collision-free in >= 90% of `dynamic-robotis` episodes; `static` stays at 100% (8 -> 7.6 goals).
/// `docs/results/baselines/` shows the sweep in every scenario.
pub const REACTIVE_MARGIN: f32 = 0.15;

/// The oracle's plans: four actions held for these many periods each (2 + 4 + 8 + 16 = 30
/// periods, 6 s).
pub const PLAN_SEGMENTS: [u32; 4] = [2, 4, 8, 16];

/// Cell size of the oracle's distance field (m).
const FIELD_CELL: f32 = 0.05;

/// Extra clearance of the grid's wall check: half a cell's diagonal, the farthest a point is from
/// its cell's centre (m).
const FIELD_SLACK: f32 = 0.5 * FIELD_CELL * core::f32::consts::SQRT_2;

/// The oracle prefers to pass moving obstacles at least this much beyond its margin (m) ...
const CLEARANCE_SOFT: f32 = 0.05;

/// ... at this cost per metre short of it (m of path to the goal per m of clearance).
const CLEARANCE_WEIGHT: f32 = 4.0;

/// Seed offset of the oracle's own generator (position error), apart from the world's.
const ORACLE_SEED: u64 = 0x0_0AC1E;

/// A scripted controller (serialised as `{"kind": "reactive", "margin": 0.15}`, ...).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum Controller {
    /// Action 4 (full left turn) every period.
    Circle,
    /// The scan-only avoider.
    Reactive {
        /// Clearance beyond the collision distance it keeps from scan points (m).
        margin: f32,
    },
    /// The planner that knows the obstacles' true states.
    Oracle {
        /// Clearance beyond the collision distance it keeps (m).
        margin: f32,
        /// Standard deviation of the error of the obstacle positions it is told (m, per axis).
        position_error: f32,
        /// How it predicts the random walkers.
        futures: Futures,
        /// How fast its clearance from a mover that neither follows a known path nor gives way
        /// (a random walker, a pedestrian blind to the robot) grows along a plan, as a fraction
        /// of that mover's speed: the keep distance at time t of a plan is `collision_distance +
        /// margin + spread x speed x t`. 0: none (the oracle of `docs/results/baselines/`).
        #[serde(default)]
        spread: f32,
    },
    /// The dynamic window controller on the scan.
    Dwb {
        /// The speeds it may command.
        envelope: Envelope,
        /// Clearance beyond the collision distance it keeps from scan points (m).
        margin: f32,
    },
}

/// How the oracle predicts the obstacles over its plan horizon.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Futures {
    /// [`World::predict_obstacle`]: orbits exactly, random walkers straight on at their current
    /// velocity (what their state tells).
    Extrapolated,
    /// A copy of the environment stepped with the robot stopped: the walkers' next turns and
    /// bounces too (they come from the world's generator, and the robot takes no part in their
    /// collisions). Exact until the robot reaches a goal (the new goal's draw shifts the
    /// generator). A bound, not a controller a robot could run.
    Simulated,
}

impl Controller {
    /// Short name for tables: `circle`, `reactive`, `oracle (margin 2 cm)`, ...
    pub fn label(&self) -> String {
        match *self {
            Controller::Circle => "circle".into(),
            Controller::Reactive { margin } => {
                format!("reactive (28-value state, margin {:.0} cm)", 100.0 * margin)
            }
            Controller::Oracle {
                margin,
                position_error,
                futures,
                spread,
            } => {
                let mut label = format!("oracle (margin {:.0} cm", 100.0 * margin);
                if position_error > 0.0 {
                    label += &format!(", positions +-{:.0} cm", 100.0 * position_error);
                }
                if spread > 0.0 {
                    label += &format!(", spread {spread:.2} x speed");
                }
                if futures == Futures::Simulated {
                    label += ", walkers' futures known";
                }
                label + ")"
            }
            Controller::Dwb { envelope, margin } => format!(
                "dwb ({}, margin {:.0} cm)",
                match envelope {
                    Envelope::Learner => "learner's envelope, 0.15 m/s, 1.5 rad/s",
                    Envelope::Burger => "Burger's envelope, 0.22 m/s, 2.84 rad/s",
                },
                100.0 * margin
            ),
        }
    }
}

/// One controller over a set of evaluation episodes.
#[derive(Clone, Debug)]
pub struct BaselineRun {
    /// Every episode, in order.
    pub episodes: Vec<EpisodeStats>,
    /// Their figures.
    pub stats: RolloutStats,
    /// What the environment ran with (the scenario's sensor and drive where the caller left the
    /// defaults).
    pub params: EnvParams,
}

/// One row of `sim-host baseline --json`: the controller, the episodes and their [`Figures`]
/// under the names `trainer-host eval --json` gives them.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BaselineReport {
    /// The scenario, as given.
    pub scenario: String,
    /// The controller and its settings.
    pub controller: Controller,
    /// Its name for tables ([`Controller::label`]).
    pub label: String,
    /// Seed of the evaluation episodes (`trainer-host eval --seed`'s).
    pub seed: u64,
    /// The episodes' figures.
    #[serde(flatten)]
    pub figures: Figures,
    /// The LIDAR the episodes were sensed with.
    pub scan: ScanModel,
    /// The drive and odometry they ran with.
    pub drive: DriveModel,
}

impl BaselineRun {
    /// The run's row for `scenario` (as given), `controller` and run seed `seed`.
    pub fn report(
        &self,
        scenario: &str,
        completion_goals: u32,
        controller: Controller,
        seed: u64,
    ) -> BaselineReport {
        BaselineReport {
            scenario: scenario.to_owned(),
            controller,
            label: controller.label(),
            seed,
            figures: self
                .stats
                .figures(completion_goals, self.params.control_period),
            scan: self.params.scan,
            drive: self.params.drive,
        }
    }
}

/// Runs `controller` through evaluation episodes `0..episodes` of run seed `seed` (the episodes
/// `trainer-host eval --seed` runs). `observe` sees every event with its episode index (for a
/// trajectory file).
pub fn run_baseline<E>(
    scenario: &Scenario,
    params: &EnvParams,
    controller: Controller,
    episodes: u32,
    seed: u64,
    mut observe: impl FnMut(u32, Event<'_>) -> Result<(), E>,
) -> Result<BaselineRun, E> {
    let mut env = Env::new(scenario.clone(), params.clone());
    let mut driver = Scripted::new(controller, env.params());
    let mut out = Vec::with_capacity(episodes as usize);
    for e in 0..episodes {
        let episode_seed = eval_episode_seed(seed, e);
        let mut started = false;
        let stats = run_episode_seeing_world(
            &mut env,
            e,
            episode_seed,
            |env, obs| {
                // After the reset: a drawn scenario's world is the episode's own.
                if !started {
                    driver.start(env, episode_seed);
                    started = true;
                }
                Ok(driver.command(env, obs))
            },
            |event| observe(e, event),
        )?;
        out.push(stats);
    }
    let stats = out.iter().collect();
    Ok(BaselineRun {
        episodes: out,
        stats,
        params: env.params().clone(),
    })
}

/// A scripted controller running: the controller and what it keeps between periods. For a
/// caller that drives its own episodes (a learner taught by the oracle, `trainer-host imitate`):
/// [`Scripted::start`] after each reset, then [`Scripted::command`] each period.
pub struct Scripted {
    controller: Controller,
    /// The oracle's planner, built for the episode's world at its first period (once for a
    /// fixed world).
    planner: Option<Box<Oracle>>,
    /// DWB's last command.
    dwb: Option<Dwb>,
}

impl Scripted {
    /// `controller` for an environment with `params`.
    pub fn new(controller: Controller, params: &EnvParams) -> Self {
        let dwb = match controller {
            Controller::Dwb { envelope, margin } => {
                Some(Dwb::new(DwbParams::burger(envelope, params, margin)))
            }
            _ => None,
        };
        Self {
            controller,
            planner: None,
            dwb,
        }
    }

    /// An episode starts in `env` (reset with `episode_seed`): the oracle maps a drawn world.
    pub fn start(&mut self, env: &Env, episode_seed: u64) {
        if let Controller::Oracle { margin, spread, .. } = self.controller {
            // The oracle's map is the world's: a drawn scenario draws a new one each episode.
            if self.planner.is_none() || env.scenario().drawn.is_some() {
                let oracle = Oracle::new(env.world_scenario(), env.params(), margin, spread);
                self.planner = Some(Box::new(oracle));
            }
        }
        if let Some(p) = &mut self.planner {
            p.reset(episode_seed);
        }
        if let Some(d) = &mut self.dwb {
            d.reset();
        }
    }

    /// The command for this period's observation (an action index for circle, reactive and the
    /// oracle; wheel speeds for DWB).
    pub fn command(&mut self, env: &Env, obs: &Observation) -> Command {
        let params = env.params();
        match self.controller {
            Controller::Circle => Command::Action(4),
            Controller::Reactive { margin } => {
                Command::Action(reactive_action(params, obs, margin))
            }
            Controller::Oracle {
                position_error,
                futures,
                ..
            } => Command::Action(
                self.planner
                    .as_mut()
                    .expect("built at the episode's start")
                    .action(env, obs, position_error, futures),
            ),
            Controller::Dwb { .. } => Command::Wheels(
                self.dwb
                    .as_mut()
                    .expect("made with the controller")
                    .command(params, obs),
            ),
        }
    }

    /// The oracle's actions at the last [`Scripted::command`] whose best plan reaches the goal
    /// within 2 periods of its best plan's (bit a: action a); `None` for the other controllers.
    /// Where several first moves are as good, a learner taught any one of them is right.
    pub fn good_actions(&self) -> Option<u8> {
        self.planner.as_ref().map(|p| p.good)
    }

    /// The oracle's actions at the last [`Scripted::command`] that no plan keeps clear for its
    /// horizon (bit a: action a; a wrong move there may be a collision); `None` for the other
    /// controllers.
    pub fn doomed_actions(&self) -> Option<u8> {
        self.planner.as_ref().map(|p| p.doomed)
    }
}

/// The (v, omega) of every action, as the simulator applies them.
fn action_twists(params: &EnvParams) -> Vec<(f32, f32)> {
    (0..params.actions.angular.len())
        .map(|a| params.robot.twist(params.robot.command(&params.actions, a)))
        .collect()
}

/// The reactive controller's action for one state (module docs).
pub fn reactive_action(params: &EnvParams, obs: &Observation, margin: f32) -> usize {
    let keep = params.collision_distance + margin;
    // (action, clear, clearance, distance to goal at the arc's end).
    let mut best: Option<(usize, bool, f32, f32)> = None;
    for (a, (clearance, to_goal)) in reactive_arcs(params, obs, ALL_RAYS).into_iter().enumerate() {
        let clear = clearance >= keep;
        let better = match best {
            None => true,
            Some((_, bc, bclear, bgoal)) => match (clear, bc) {
                (true, false) => true,
                (false, true) => false,
                (true, true) => to_goal < bgoal,
                (false, false) => clearance > bclear,
            },
        };
        if better {
            best = Some((a, clear, clearance, to_goal));
        }
    }
    best.map_or(2, |b| b.0)
}

/// Whether a mover of this motion neither follows a known path nor gives way (a random walker, a
/// pedestrian blind to the robot): the movers the oracle's spread covers.
pub fn unforeseeable(motion: &Motion) -> bool {
    match motion {
        Motion::RandomWalk { .. } => true,
        Motion::Pedestrian { sees_robot, .. } => !sees_robot,
        Motion::Static | Motion::Orbit { .. } => false,
    }
}

/// The rays of `obs`'s state whose return lies on an [`unforeseeable`] mover (within 5 cm of its
/// disc, from the robot's true pose), as a mask for [`clear_actions`]. It reads the world's true
/// state, as the oracle does.
pub fn rays_on_unforeseeable(env: &Env, obs: &Observation) -> u32 {
    const SLACK: f32 = 0.05;
    let world = env.world();
    let movers: Vec<([f32; 2], f32)> = env
        .world_scenario()
        .obstacles
        .iter()
        .enumerate()
        .filter(|(_, o)| unforeseeable(&o.motion))
        .map(|(i, _)| (world.obstacle_position(i), world.obstacle_radius(i) + SLACK))
        .collect();
    let s = &obs.state;
    let p = obs.pose;
    (0..N_RAYS)
        .filter(|&i| s[i] < env.params().lidar.range_max)
        .filter(|&i| {
            let a = p.yaw + i as f32 * policy_core::frame::RAY_STEP;
            let hit = [p.x + s[i] * a.cos(), p.y + s[i] * a.sin()];
            movers
                .iter()
                .any(|(c, r)| (hit[0] - c[0]).hypot(hit[1] - c[1]) <= *r)
        })
        .fold(0u32, |m, i| m | (1 << i))
}

/// Every ray of the state, as a mask for [`clear_actions`].
pub const ALL_RAYS: u32 = (1 << N_RAYS) - 1;

/// The actions whose arc (held [`REACTIVE_LOOKAHEAD`] periods) stays `collision_distance +
/// margin` clear of the 28-value state's scan points on the rays of `rays` (bit i: ray i), as
/// bits (bit a: action a): with [`ALL_RAYS`], what the reactive controller calls clear, a
/// judgement the state alone supports.
pub fn clear_actions(params: &EnvParams, obs: &Observation, margin: f32, rays: u32) -> u8 {
    let keep = params.collision_distance + margin;
    reactive_arcs(params, obs, rays)
        .into_iter()
        .enumerate()
        .filter(|&(_, (clearance, _))| clearance >= keep)
        .fold(0u8, |m, (a, _)| m | (1 << a))
}

/// Per action, its arc held [`REACTIVE_LOOKAHEAD`] periods from the robot: the least distance to
/// a scan point of the state (on the rays of `rays`) on the way, and the distance to the goal
/// where it ends.
fn reactive_arcs(params: &EnvParams, obs: &Observation, rays: u32) -> Vec<(f32, f32)> {
    let s = &obs.state;
    let points: Vec<(f32, f32)> = (0..N_RAYS)
        .filter(|&i| rays & (1 << i) != 0 && s[i] < params.lidar.range_max)
        .map(|i| {
            let a = i as f32 * core::f32::consts::TAU / N_RAYS as f32;
            (s[i] * a.cos(), s[i] * a.sin())
        })
        .collect();
    let (d, b) = (s[IDX_GOAL_DISTANCE], s[IDX_GOAL_BEARING]);
    let goal = (d * b.cos(), d * b.sin());
    action_twists(params)
        .iter()
        .map(|&(v, w)| {
            let mut pose = Pose {
                x: 0.0,
                y: 0.0,
                yaw: 0.0,
            };
            let mut clearance = f32::INFINITY;
            for _ in 0..REACTIVE_LOOKAHEAD {
                pose = integrate_unicycle(pose, v, w, params.control_period);
                for &(px, py) in &points {
                    clearance = clearance.min((pose.x - px).hypot(pose.y - py));
                }
            }
            (clearance, (pose.x - goal.0).hypot(pose.y - goal.1))
        })
        .collect()
}

/// Distances (m) to the goal around the walls and fixed cylinders, on a grid over the scenario.
#[derive(Clone, Debug)]
struct DistanceField {
    /// Blocked: a robot centre in the cell comes too close to a wall or a fixed cylinder.
    grid: Grid,
    dist: Vec<f32>,
    goal: [f32; 2],
}

impl DistanceField {
    fn new(scenario: &Scenario, keep: f32) -> Self {
        let (x0, y0, x1, y1) = scenario.bounds();
        let mut grid = Grid::covering([x0, y0], [x1, y1], FIELD_CELL);
        for k in 0..grid.blocked.len() {
            grid.blocked[k] = static_clearance(scenario, grid.centre(k)) < keep;
        }
        Self {
            dist: vec![f32::INFINITY; grid.blocked.len()],
            grid,
            goal: [f32::NAN; 2],
        }
    }

    fn blocked(&self, p: [f32; 2]) -> bool {
        self.grid.blocked[self.grid.cell_of(p)]
    }

    /// The wavefront from the goal's cell over the free cells, when the goal changed.
    fn set_goal(&mut self, goal: [f32; 2]) {
        if goal == self.goal {
            return;
        }
        self.goal = goal;
        self.grid
            .wavefront([self.grid.cell_of(goal)], &mut self.dist);
    }

    /// Distance to the goal from `p` (m): the field's value plus the step to the cell's centre;
    /// off the free cells, a large value growing with the straight-line distance.
    fn at(&self, p: [f32; 2]) -> f32 {
        let d = self.dist[self.grid.cell_of(p)];
        let straight = (p[0] - self.goal[0]).hypot(p[1] - self.goal[1]);
        if d.is_finite() { d } else { 100.0 + straight }
    }
}

/// The oracle's planner state: the distance field, its generator and the plan it follows.
struct Oracle {
    field: DistanceField,
    twists: Vec<(f32, f32)>,
    rng: ChaCha8Rng,
    /// Clearance beyond the collision distance it keeps (m).
    margin: f32,
    /// Predicted centres of the moving obstacles per plan period: `[k][m]`, with `movers[m]`.
    predicted: Vec<Vec<[f32; 2]>>,
    movers: Vec<usize>,
    /// Per mover, how fast the clearance kept from it grows along a plan (m/s): `spread` x its
    /// speed for the movers it cannot foresee, 0 for orbits.
    growth: Vec<f32>,
    /// `Controller::Oracle::spread`.
    spread: f32,
    /// Periods before the action chosen now reaches the wheels: the command latency's queue
    /// (`Env::pending_commands`), which a plan starts after, at the pose it leaves the robot in.
    lead: usize,
    /// Per mover, whether the spread leaves it out: an orbit (known exactly) or a pedestrian who
    /// sees the robot (and gives way: a growing clearance from those freezes the robot, 84% of
    /// `people` episodes stalled at spread 0.5).
    foreseen: Vec<bool>,
    /// The plan chosen last period, one action per period (its rest is a candidate now, so a
    /// plan found safe stays available while it is followed).
    plan: Vec<usize>,
    candidate: Vec<usize>,
    /// The actions whose best plan is within [`GOOD_PLAN_SLACK`] of the best plan's, as bits
    /// (bit a: action a), at the last [`Oracle::action`].
    good: u8,
    /// The actions whose every plan comes too close before the horizon, as bits, at the last
    /// [`Oracle::action`].
    doomed: u8,
}

/// Plans within this many periods to the goal of the best one are as good (a teacher's set of
/// right answers, `Scripted::good_actions`): 2 periods, 0.4 s.
const GOOD_PLAN_SLACK: f32 = 2.0;

/// The actions whose best plan's periods to the goal (`by_first[a]`) pass `test`, as bits.
fn actions_where(by_first: &[f32], test: impl Fn(f32) -> bool) -> u8 {
    by_first
        .iter()
        .enumerate()
        .filter(|&(_, &p)| test(p))
        .fold(0u8, |m, (a, _)| m | (1 << a))
}

/// Plan `code` (its segments' actions as base-`n` digits) as one action per period, into `out`.
fn expand_plan(code: usize, n: usize, out: &mut Vec<usize>) {
    out.clear();
    let mut c = code;
    for &len in &PLAN_SEGMENTS {
        out.extend(std::iter::repeat_n(c % n, len as usize));
        c /= n;
    }
}

/// [`PlanScore::periods_to_goal`] of a plan that is never safe: every unsafe plan counts this
/// less the periods it stays safe, more than any safe plan's.
const UNSAFE_PERIODS: f32 = 1.0e6;

/// How a plan fares: periods it stays safe, the period it reaches the goal (`u32::MAX`: not), the
/// field's distance to the goal where it ends.
#[derive(Clone, Copy, Debug)]
struct PlanScore {
    safe: u32,
    reached: u32,
    cost: f32,
}

impl PlanScore {
    /// The plan as one number, lower better, in the order of [`PlanScore::better_than`] up to
    /// ties: a plan safe for the whole horizon takes the periods to its goal (or the horizon and
    /// its cost, metres to go, as periods at `per_period` metres each); an unsafe one is worse
    /// than any safe one, the sooner unsafe the worse.
    fn periods_to_goal(&self, horizon: u32, per_period: f32) -> f32 {
        if self.safe < horizon {
            UNSAFE_PERIODS - self.safe as f32
        } else if self.reached != u32::MAX {
            self.reached as f32 + self.cost / per_period
        } else {
            horizon as f32 + self.cost / per_period
        }
    }

    /// Safe for the whole horizon first, then the sooner goal, then the lower cost; among unsafe
    /// plans, the one safe longer.
    fn better_than(&self, other: &PlanScore, horizon: u32) -> bool {
        let (a, b) = (self.safe >= horizon, other.safe >= horizon);
        match (a, b) {
            (true, false) => true,
            (false, true) => false,
            (false, false) => {
                self.safe > other.safe || (self.safe == other.safe && self.cost < other.cost)
            }
            (true, true) => {
                self.reached < other.reached
                    || (self.reached == other.reached && self.cost < other.cost)
            }
        }
    }
}

impl Oracle {
    fn new(scenario: &Scenario, params: &EnvParams, margin: f32, spread: f32) -> Self {
        Self {
            // Walls and fixed cylinders are checked on the grid, with half a cell's diagonal more
            // clearance so that the grid never lets the robot closer than the margin.
            field: DistanceField::new(scenario, params.collision_distance + margin + FIELD_SLACK),
            twists: action_twists(params),
            rng: ChaCha8Rng::seed_from_u64(ORACLE_SEED),
            margin,
            predicted: Vec::new(),
            movers: scenario
                .obstacles
                .iter()
                .enumerate()
                .filter(|(_, o)| o.motion != Motion::Static)
                .map(|(i, _)| i)
                .collect(),
            growth: Vec::new(),
            spread,
            lead: 0,
            foreseen: scenario
                .obstacles
                .iter()
                .filter(|o| o.motion != Motion::Static)
                .map(|o| !unforeseeable(&o.motion))
                .collect(),
            plan: Vec::new(),
            candidate: Vec::new(),
            good: 0,
            doomed: 0,
        }
    }

    fn reset(&mut self, episode_seed: u64) {
        self.rng = ChaCha8Rng::seed_from_u64(episode_seed ^ ORACLE_SEED);
        self.plan.clear();
    }

    /// Follows `actions` (one per period) from `pose`.
    fn score(
        &self,
        world: &World,
        params: &EnvParams,
        pose: Pose,
        goal: (f32, f32),
        keep: f32,
        actions: &[usize],
    ) -> PlanScore {
        let dt = params.control_period;
        let reach = params.goal_radius - 0.02;
        let mut pose = pose;
        let mut score = PlanScore {
            safe: 0,
            reached: u32::MAX,
            cost: 0.0,
        };
        let mut clearance = f32::INFINITY;
        for (k, &a) in actions.iter().enumerate() {
            let (v, w) = self.twists[a];
            pose = integrate_unicycle(pose, v, w, dt);
            let p = [pose.x, pose.y];
            let t = (self.lead + k + 1) as f32 * dt;
            let mut nearest = f32::INFINITY;
            for ((o, &i), &g) in self.predicted[k].iter().zip(&self.movers).zip(&self.growth) {
                let gap = (p[0] - o[0]).hypot(p[1] - o[1]) - world.obstacle_radius(i);
                nearest = nearest.min(gap - g * t);
            }
            if self.field.blocked(p) || nearest < keep {
                break;
            }
            clearance = clearance.min(nearest);
            score.safe = k as u32 + 1;
            // After the goal the plan goes on (a goal on a cylinder's path must also be left).
            if score.reached == u32::MAX && (p[0] - goal.0).hypot(p[1] - goal.1) < reach {
                score.reached = k as u32 + 1;
            }
        }
        // Passing closer than CLEARANCE_SOFT to a moving obstacle costs as much as ending up to
        // CLEARANCE_WEIGHT x the shortfall farther from the goal: the margin is a hard limit,
        // this keeps the planner off it when the way is free (LIDAR noise reads 1 cm sd).
        let shortfall = (keep + CLEARANCE_SOFT - clearance).max(0.0);
        score.cost = CLEARANCE_WEIGHT * shortfall
            + if score.reached == u32::MAX {
                self.field.at([pose.x, pose.y])
            } else {
                0.0
            };
        score
    }

    /// Per mover, how fast the clearance kept from it grows along a plan now (m/s).
    fn mover_growth(&self, world: &World) -> Vec<f32> {
        self.movers
            .iter()
            .zip(&self.foreseen)
            .map(|(&i, &foreseen)| {
                let [vx, vy] = world.obstacle_velocity(i);
                if foreseen {
                    0.0
                } else {
                    self.spread * vx.hypot(vy)
                }
            })
            .collect()
    }

    fn action(
        &mut self,
        env: &Env,
        obs: &Observation,
        position_error: f32,
        futures: Futures,
    ) -> usize {
        let params = env.params();
        let margin = self.margin;
        self.field.set_goal([obs.goal.0, obs.goal.1]);
        let world: &World = env.world();
        let dt = params.control_period;
        let horizon: u32 = PLAN_SEGMENTS.iter().sum();
        let offsets: Vec<[f32; 2]> = self
            .movers
            .iter()
            .map(|_| {
                if position_error > 0.0 {
                    let (a, b) = gaussian_pair(&mut self.rng);
                    [position_error * a, position_error * b]
                } else {
                    [0.0, 0.0]
                }
            })
            .collect();
        self.growth = self.mover_growth(world);
        // With command latency the robot first follows the commands already sent: plans start
        // where those leave it, that many periods on (the oracle knows its own queue).
        self.lead = env.pending_commands().len();
        let start = env.pending_commands().fold(obs.pose, |pose, command| {
            let (v, w) = params.robot.twist(command);
            integrate_unicycle(pose, v, w, dt)
        });
        // Only moving obstacles are predicted: with none, there is nothing to simulate.
        let simulate = futures == Futures::Simulated && !self.movers.is_empty();
        let mut copy = simulate.then(|| env.clone());
        let lead = self.lead as u32;
        if let Some(copy) = copy.as_mut() {
            for _ in 0..lead {
                copy.step(usize::MAX);
            }
        }
        self.predicted = (lead + 1..=lead + horizon)
            .map(|k| {
                if let Some(copy) = copy.as_mut() {
                    // An action past the table is a stop (`Env::step`).
                    copy.step(usize::MAX);
                }
                self.movers
                    .iter()
                    .zip(&offsets)
                    .map(|(&i, off)| {
                        let p = match &copy {
                            Some(copy) => copy.world().obstacle_position(i),
                            None => world.predict_obstacle(i, k as f32 * dt),
                        };
                        [p[0] + off[0], p[1] + off[1]]
                    })
                    .collect()
            })
            .collect();
        let keep = params.collision_distance + margin;
        let n = self.twists.len();
        // The best plan's score and its code (`None`: the carried-over plan, in `self.plan`).
        let mut best: Option<(PlanScore, Option<usize>)> = None;
        // Last period's plan, one period on, held one period longer at its end.
        // The best plan that starts with each action, as periods to the goal.
        let mut by_first = vec![f32::INFINITY; n];
        let per_period = params.actions.linear * dt;
        let mut note = |first: usize, score: &PlanScore| {
            let periods = score.periods_to_goal(horizon, per_period);
            by_first[first] = by_first[first].min(periods);
        };
        if let Some(&last) = self.plan.last() {
            self.plan.remove(0);
            self.plan.push(last);
            let score = self.score(world, params, start, obs.goal, keep, &self.plan);
            note(self.plan[0], &score);
            best = Some((score, None));
        }
        for code in 0..n.pow(PLAN_SEGMENTS.len() as u32) {
            expand_plan(code, n, &mut self.candidate);
            let score = self.score(world, params, start, obs.goal, keep, &self.candidate);
            note(code % n, &score);
            if best
                .as_ref()
                .is_none_or(|(b, _)| score.better_than(b, horizon))
            {
                best = Some((score, Some(code)));
            }
        }
        if let Some((_, Some(code))) = best {
            expand_plan(code, n, &mut self.plan);
        }
        let fastest = by_first.iter().copied().fold(f32::INFINITY, f32::min);
        self.good = actions_where(&by_first, |p| p <= fastest + GOOD_PLAN_SLACK);
        self.doomed = actions_where(&by_first, |p| p > UNSAFE_PERIODS - horizon as f32);
        self.plan[0]
    }
}
