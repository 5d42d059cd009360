//! The environment: one robot in one scenario, stepped one control period at a time.
//!
//! # One step ([`Env::step`])
//! 1. The action index becomes the saturated wheel command of policy-core
//!    (`RobotLimits::command`), and that command the body twist (v, omega) (`RobotLimits::twist`);
//!    an index outside the table is a stop. The robot moves as a unicycle holding (v, omega) for
//!    `control_period`, integrated exactly (closed-form circular arc, in f64).
//! 2. The clock advances by `control_period`; obstacles move to the new time.
//! 3. The LIDAR casts 24 rays from the robot's centre; Gaussian noise (sd `scan.noise_sd`,
//!    `ScanModel::sense_rays`) is added to the rays that hit something; a ray with no hit within
//!    `range_max` reads `range_max`. A real sensor's beams: `ScanModel::sense_beams`, then pooling.
//! 4. The 28-value state is built by policy-core's `assemble_state` (the robot's code), which also
//!    applies the range cleaning rule.
//! 5. Collision: `d_o < collision_distance`, `d_o` the minimum of the cleaned, noisy ranges in the
//!    state (docs/SPEC.md section 3; ROBOTIS ML's ROS 2 `dqn_environment.py`). Goal:
//!    `d_g < goal_radius`, only if no collision.
//! 6. Reward (paper Eq. 15, piecewise): collision -> `collision_reward`; goal -> `goal_reward`;
//!    otherwise `yaw_scale * r_yaw(a) * r_d + r_ob`. [`RewardTerms`] holds the terms, and always
//!    `reward == yaw_scale * yaw * distance + obstacle + terminal` (on a collision or goal step the
//!    shaping terms are 0 and `terminal` holds the whole reward).
//! 7. On a goal the next goal is drawn (scenario rule), `d_start` becomes the distance from the
//!    robot to it, and the episode goes on: the returned observation already shows the new goal.
//! 8. `terminated` = collision; `truncated` = the step count reached `max_steps` without a
//!    collision.
//!
//! # A real robot's sensor and drive (options, docs/SPEC.md section 22)
//! With `scan.beams > 0` step 3 casts that many beams ([`World::cast_beams`]), adds noise and
//! faults ([`ScanModel`]) and pools them into the 24 ranges with policy-core's `pool_sectors`;
//! the collision and the obstacle term then use the true distance from the robot's centre to the
//! nearest shape, since a faulty reading must neither make nor hide a collision. With
//! [`DriveModel`] the command of step 1 waits `command_latency` periods, the wheels miss their
//! speeds by `wheel_noise`, and the state is built from the odometry pose, which drifts; the goal
//! test and the reward then use the true pose. Every option off, nothing of the above runs and
//! no extra random number is drawn.

use policy_core::action::{ActionTable, N_ACTIONS, RobotLimits, WheelCommand};
use std::collections::VecDeque;

use policy_core::scan::{ScanGeometry, pool_sectors};
use policy_core::state::{
    IDX_GOAL_BEARING, IDX_GOAL_DISTANCE, IDX_MIN_RANGE, LidarLimits, N_RAYS, Pose, STATE_LEN,
    assemble_state, goal_polar, wrap_angle,
};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::goals::GoalSpawner;
use crate::reward::{distance_rate, yaw_reward};
use crate::scenario::Scenario;
use crate::sensor::gaussian_pair;
use crate::sensor::{DriveModel, ScanModel, beam_directions};
use crate::world::World;

/// The random generator of an environment: every draw (noise, goals, obstacle headings) comes
/// from this one generator, seeded by [`Env::reset`].
pub type EnvRng = ChaCha8Rng;

/// Parameters of an environment that are not part of the scenario. Every default is from
/// docs/SPEC.md (sections 1, 3, 4).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EnvParams {
    /// Steps per episode before truncation. Default 500: paper Sec. 5.3 / docs/SPEC.md section 4.
    pub max_steps: u32,
    /// Simulated time per step (s). Default 0.2: one action per LDS-01 scan at 5 Hz, docs/SPEC.md
    /// section 1.
    pub control_period: f32,
    /// LIDAR range limits. Default 0.12 to 3.5 m: LDS-01 datasheet, docs/SPEC.md section 1.
    pub lidar: LidarLimits,
    /// The discrete actions. Default: paper Table 1 (0.15 m/s; -1.5, -0.75, 0, 0.75, 1.5 rad/s).
    pub actions: ActionTable,
    /// Wheel geometry and saturation. Default: TurtleBot3 Burger, docs/SPEC.md section 1 /
    /// policy-core.
    pub robot: RobotLimits,
    /// Radius of the robot's disc (m). Default 0.105: TurtleBot3 Burger, docs/SPEC.md section 1.
    pub robot_radius: f32,
    /// Factor of the shaped step reward `yaw_scale * r_yaw * r_d`. Default 5: paper Eq. 14.
    pub yaw_scale: f32,
    /// Reward of a step that reaches the goal. Default 500: paper Eq. 15 (ROBOTIS stage 4 used
    /// 1000).
    pub goal_reward: f32,
    /// Reward of a collision step. Default -1000: paper Eq. 15 (ROBOTIS stage 4 used -500).
    pub collision_reward: f32,
    /// Obstacle term `r_ob` when `d_o < obstacle_distance`. Default -5: paper Eq. 13.
    pub obstacle_reward: f32,
    /// Distance (m) under which the obstacle term applies. Default 0.5: paper Eq. 13.
    pub obstacle_distance: f32,
    /// The goal is reached when `d_g` is below this (m). Default 0.2: ROBOTIS, docs/SPEC.md
    /// section 3.
    pub goal_radius: f32,
    /// A collision is `d_o` below this (m). Default 0.15: ROBOTIS ML's ROS 2
    /// `dqn_environment.py`, docs/SPEC.md section 3.
    pub collision_distance: f32,
    /// The LIDAR's beams, noise and faults. Default: the paper's 24 exact rays (docs/SPEC.md
    /// section 22); presets `lds01`, `lds02` ([`ScanModel::preset`]).
    pub scan: ScanModel,
    /// Command latency, wheel-speed noise, odometry drift. Default: none (docs/SPEC.md section 22).
    pub drive: DriveModel,
}

impl EnvParams {
    /// Checks what a front end may get wrong (steps, period, sensor, drive); the message names
    /// the field.
    pub fn validate(&self) -> Result<(), String> {
        if self.max_steps == 0 {
            return Err("max_steps must be > 0".into());
        }
        if !(self.control_period.is_finite() && self.control_period > 0.0) {
            return Err(format!(
                "control_period = {}: must be a positive number of seconds",
                self.control_period
            ));
        }
        self.scan.validate()?;
        self.drive.validate()?;
        if !self.scan.is_paper_rays() {
            // Evenly spaced beams from 24 on reach every sector, but a float may put 24 beams
            // on sector edges two to a sector: pool a dummy scan to be sure.
            let n = self.scan.beams as usize;
            pool_sectors(&vec![1.0; n], scan_geometry(&self.scan), &self.lidar).map_err(|e| {
                format!(
                    "scan.beams = {n} with angle_offset {}: {e}",
                    self.scan.angle_offset
                )
            })?;
        }
        Ok(())
    }

    /// These parameters with the sensor and drive that `scenario` names where these leave them
    /// at their defaults (the paper's 24 rays, no drive effects): a scenario file's `scan` and
    /// `[drive]` are its defaults, a caller's other choice wins. [`Env::new`] applies it.
    pub fn for_scenario(mut self, scenario: &Scenario) -> Self {
        if let Some(scan) = scenario.scan
            && self.scan == ScanModel::PAPER
        {
            self.scan = scan;
        }
        if let Some(drive) = scenario.drive
            && self.drive.is_off()
        {
            self.drive = drive;
        }
        self
    }
}

/// The distance (m) from `pose` to `point`: the reward's `d_start` (paper Eq. 12), the detour's
/// straight drive (`crate::rollout::straight_steps`), the trainer's progress shaping. `hypot`,
/// not the state's `policy_core::state::goal_polar` (`sqrtf` of the squares, for the Cortex-M7):
/// the two may differ in the last bit, and every committed `d_start` and shaped run used this.
pub fn distance_to(pose: Pose, point: (f32, f32)) -> f32 {
    (point.0 - pose.x).hypot(point.1 - pose.y)
}

/// Where the beams of `scan` point, as a LaserScan says it.
pub fn scan_geometry(scan: &ScanModel) -> ScanGeometry {
    ScanGeometry {
        angle_min: scan.angle_offset,
        angle_increment: scan.angle_increment(),
    }
}

impl Default for EnvParams {
    fn default() -> Self {
        Self {
            max_steps: 500,
            control_period: 0.2,
            lidar: LidarLimits::LDS01,
            actions: ActionTable::PAPER,
            robot: RobotLimits::BURGER,
            robot_radius: 0.105,
            yaw_scale: 5.0,
            goal_reward: 500.0,
            collision_reward: -1000.0,
            obstacle_reward: -5.0,
            obstacle_distance: 0.5,
            goal_radius: 0.2,
            collision_distance: 0.15,
            scan: ScanModel::PAPER,
            drive: DriveModel::default(),
        }
    }
}

/// What the robot sees after a reset or a step.
#[derive(Clone, Debug)]
pub struct Observation {
    /// The 28-value state of paper Eq. 10 (raw, not normalised), built by `assemble_state`.
    pub state: [f32; STATE_LEN],
    /// The LIDAR's ranges before the cleaning rule (m): what the sensor would put on the bus.
    pub ranges: [f32; N_RAYS],
    /// The robot's pose.
    pub pose: Pose,
    /// The pose the robot senses of itself (odometry): `pose` unless the odometry drifts
    /// (`DriveModel`). The state is built from it.
    pub odom: Pose,
    /// The current goal (m).
    pub goal: (f32, f32),
    /// Simulated time since the reset (s).
    pub time: f32,
}

/// The reward's terms: `reward == yaw_scale * yaw * distance + obstacle + terminal` (yaw_scale 5 by
/// default). On a collision or goal step `yaw`, `distance` and `obstacle` are 0 and `terminal` is
/// the whole reward (paper Eq. 15 replaces the shaped reward).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RewardTerms {
    /// `r_yaw(a)` of paper Eq. 11, in [-1, 1].
    pub yaw: f32,
    /// `r_d = 2^(d_g / d_start)` of paper Eq. 12.
    pub distance: f32,
    /// `r_ob` of paper Eq. 13 (0 or `obstacle_reward`).
    pub obstacle: f32,
    /// `goal_reward` or `collision_reward` on such a step, else 0.
    pub terminal: f32,
}

/// Details of one step.
#[derive(Clone, Debug)]
pub struct StepInfo {
    /// The goal was reached this step (a new goal is in `Step::obs`).
    pub goal_reached: bool,
    /// The robot collided this step (`terminated`).
    pub collision: bool,
    /// Distance to the goal the reward was computed for (m): the goal reached, on a goal step.
    pub distance: f32,
    /// The robot's pose after the step.
    pub pose: Pose,
    /// The reward's terms.
    pub terms: RewardTerms,
    /// Steps taken in this episode, this one included (1 after the first step).
    pub step: u32,
    /// Goals reached so far in this episode, this step included.
    pub goals: u32,
}

/// The result of one step.
#[derive(Clone, Debug)]
pub struct Step {
    /// The observation after the step.
    pub obs: Observation,
    /// The reward.
    pub reward: f32,
    /// The episode ended in a terminal state (a collision).
    pub terminated: bool,
    /// The episode hit its step limit (not a terminal state: bootstrap through it).
    pub truncated: bool,
    /// Details.
    pub info: StepInfo,
}

/// One TurtleBot3 in one scenario.
#[derive(Clone, Debug)]
pub struct Env {
    scenario: Scenario,
    /// A drawn scenario's world of the current episode (`Scenario::drawn`); none for a fixed one.
    episode_world: Option<Scenario>,
    params: EnvParams,
    world: World,
    spawner: GoalSpawner,
    rng: EnvRng,
    /// Saturated angular velocity of each action (rad/s), to pick the yaw term of a raw command.
    action_omegas: [f32; N_ACTIONS],
    pose: Pose,
    /// The odometry pose (`pose` unless it drifts).
    odom: Pose,
    goal: [f32; 2],
    d_start: f32,
    steps: u32,
    goals_reached: u32,
    ranges: [f32; N_RAYS],
    state: [f32; STATE_LEN],
    /// Beam directions in the robot frame (empty for the paper's rays).
    beam_dirs: Vec<[f32; 2]>,
    /// The last scan's beams as the sensor reports them, faults encoded (empty for the paper's
    /// rays).
    beams: Vec<f32>,
    /// Which beams hit something (scratch).
    beam_hits: Vec<bool>,
    /// Commands chosen but not yet applied, oldest first (`command_latency` of them).
    pending: VecDeque<WheelCommand>,
}

impl Env {
    /// An environment for `scenario`, already reset with seed 0, with `params` as
    /// [`EnvParams::for_scenario`] completes them from the scenario's sensor and drive
    /// ([`Env::params`] gives what it runs with).
    ///
    /// # Panics
    /// If `params` fails [`EnvParams::validate`] (front ends call it first, for a clear error).
    pub fn new(scenario: Scenario, params: EnvParams) -> Env {
        let params = params.for_scenario(&scenario);
        if let Err(e) = params.validate() {
            panic!("invalid EnvParams: {e}");
        }
        let beam_dirs = if params.scan.is_paper_rays() {
            Vec::new()
        } else {
            beam_directions(&params.scan)
        };
        let world = World::new(&scenario, params.robot_radius);
        let spawner = GoalSpawner::new(&scenario.goals, &scenario.obstacles);
        let action_omegas = core::array::from_fn(|i| {
            params
                .robot
                .twist(params.robot.command(&params.actions, i))
                .1
        });
        let mut env = Env {
            episode_world: None,
            pose: scenario.robot.start,
            odom: scenario.robot.start,
            beams: vec![0.0; beam_dirs.len()],
            beam_hits: vec![false; beam_dirs.len()],
            beam_dirs,
            pending: VecDeque::with_capacity(params.drive.command_latency as usize + 1),
            scenario,
            params,
            world,
            spawner,
            rng: EnvRng::seed_from_u64(0),
            action_omegas,
            goal: [0.0; 2],
            d_start: 0.0,
            steps: 0,
            goals_reached: 0,
            ranges: [0.0; N_RAYS],
            state: [0.0; STATE_LEN],
        };
        env.reset(0);
        env
    }

    /// Starts a fresh episode: reseeds the generator with `seed`, puts the robot at the start pose,
    /// the obstacles at their start positions and the first goal in place.
    pub fn reset(&mut self, seed: u64) -> Observation {
        self.rng = EnvRng::seed_from_u64(seed);
        self.steps = 0;
        self.goals_reached = 0;
        if let Some(drawn) = &self.scenario.drawn {
            // A new world each episode, from the episode seed alone.
            let world = drawn.draw(
                seed,
                self.params.robot_radius,
                &self.scenario.name,
                self.scenario.completion_goals,
            );
            self.world = World::new(&world, self.params.robot_radius);
            self.spawner = GoalSpawner::new(&world.goals, &world.obstacles);
            self.episode_world = Some(world);
        }
        self.pose = self.world_scenario().robot.start;
        self.odom = self.pose;
        self.pending.clear();
        self.pending
            .extend((0..self.params.drive.command_latency).map(|_| WheelCommand::STOP));
        self.world.reset(&mut self.rng);
        self.world.set_robot_pose(self.pose);
        self.goal = self.spawner.first();
        self.d_start = self.goal_distance();
        self.sense();
        self.observation()
    }

    /// One control period with action `action` (0..5, paper Table 1); out of range is a stop.
    pub fn step(&mut self, action: usize) -> Step {
        if action >= N_ACTIONS {
            return self.step_command(WheelCommand::STOP);
        }
        let cmd = self.params.robot.command(&self.params.actions, action);
        self.step_inner(cmd, action)
    }

    /// One control period with wheel velocities `cmd` (rad/s), saturated like an action's (for the
    /// robot on the bus). The yaw term uses the action whose angular velocity is nearest.
    pub fn step_command(&mut self, cmd: WheelCommand) -> Step {
        let r = &self.params.robot;
        let within = |x: f32| x.is_finite() && x.abs() <= r.max_wheel_speed;
        // A command within the limits is used as given (so an action's own command moves the robot
        // bit for bit like the action); anything else goes through the saturation of policy-core.
        let cmd = if within(cmd.left) && within(cmd.right) {
            cmd
        } else {
            let (v, w) = r.twist(cmd);
            r.wheels(v, w)
        };
        let w = r.twist(cmd).1;
        let mut nearest = 0;
        for (i, wi) in self.action_omegas.iter().enumerate() {
            if (wi - w).abs() < (self.action_omegas[nearest] - w).abs() {
                nearest = i;
            }
        }
        self.step_inner(cmd, nearest)
    }

    fn step_inner(&mut self, cmd: WheelCommand, yaw_action: usize) -> Step {
        let cmd = self.drive_command(cmd);
        let (v, w) = self.params.robot.twist(cmd);
        self.pose = integrate_unicycle(self.pose, v, w, self.params.control_period);
        self.odom = if self.params.drive.odometry_drifts() {
            self.odometry(v, w)
        } else {
            self.pose
        };
        self.steps += 1;
        let period = self.params.control_period;
        let time = self.steps as f64 * period as f64;
        self.world.advance(time, period, &mut self.rng);
        self.world.set_robot_pose(self.pose);
        self.sense();

        let p = &self.params;
        // What the world knows: the state's own figures, unless the robot's sensing is faulty.
        let (d_g, bearing) = if p.drive.odometry_drifts() {
            goal_polar(self.pose, (self.goal[0], self.goal[1]))
        } else {
            (self.state[IDX_GOAL_DISTANCE], self.state[IDX_GOAL_BEARING])
        };
        let d_o = if p.scan.is_paper_rays() {
            self.state[IDX_MIN_RANGE]
        } else {
            self.world.nearest_shape_distance(self.pose)
        };
        let collision = d_o < p.collision_distance;
        let goal_reached = !collision && d_g < p.goal_radius;
        let terms = if collision {
            RewardTerms {
                terminal: p.collision_reward,
                ..RewardTerms::default()
            }
        } else if goal_reached {
            RewardTerms {
                terminal: p.goal_reward,
                ..RewardTerms::default()
            }
        } else {
            RewardTerms {
                yaw: yaw_reward(bearing, yaw_action),
                distance: distance_rate(d_g, self.d_start),
                obstacle: if d_o < p.obstacle_distance {
                    p.obstacle_reward
                } else {
                    0.0
                },
                terminal: 0.0,
            }
        };
        let reward = p.yaw_scale * terms.yaw * terms.distance + terms.obstacle + terms.terminal;
        if goal_reached {
            self.goals_reached += 1;
            self.goal = self.spawner.respawn(self.goal, &mut self.rng);
            self.d_start = self.goal_distance();
            self.state = assemble_state(
                &self.ranges,
                self.odom,
                (self.goal[0], self.goal[1]),
                &self.params.lidar,
            );
        }
        Step {
            obs: self.observation(),
            reward,
            terminated: collision,
            truncated: !collision && self.steps >= self.params.max_steps,
            info: StepInfo {
                goal_reached,
                collision,
                distance: d_g,
                pose: self.pose,
                terms,
                step: self.steps,
                goals: self.goals_reached,
            },
        }
    }

    /// The command the wheels follow this period: `cmd` after the latency queue, with the wheels'
    /// speed errors.
    fn drive_command(&mut self, cmd: WheelCommand) -> WheelCommand {
        let drive = self.params.drive;
        let cmd = if drive.command_latency > 0 {
            self.pending.push_back(cmd);
            self.pending.pop_front().unwrap_or(WheelCommand::STOP)
        } else {
            cmd
        };
        if drive.wheel_noise > 0.0 {
            let (a, b) = gaussian_pair(&mut self.rng);
            WheelCommand {
                left: cmd.left * (1.0 + drive.wheel_noise * a),
                right: cmd.right * (1.0 + drive.wheel_noise * b),
            }
        } else {
            cmd
        }
    }

    /// The odometry pose after the robot moved at twist (`v`, `w`) for a period:
    /// the same motion with the odometry's errors, applied to the odometry pose.
    fn odometry(&mut self, v: f32, w: f32) -> Pose {
        let drive = self.params.drive;
        let dt = self.params.control_period;
        let (a, b) = gaussian_pair(&mut self.rng);
        let distance = v * dt;
        let turn = w * dt;
        let sensed_distance = distance + drive.odom_noise_trans * distance.abs() * a;
        let sensed_turn = turn + drive.odom_noise_rot * turn.abs() * b;
        integrate_unicycle(self.odom, sensed_distance / dt, sensed_turn / dt, dt)
    }

    /// Casts the LIDAR (with noise) and rebuilds the state.
    fn sense(&mut self) {
        if !self.params.scan.is_paper_rays() {
            self.sense_beams();
            return;
        }
        let (lidar, scan) = (self.params.lidar, self.params.scan);
        let hits = self
            .world
            .cast_rays(self.pose, scan.range_max, &mut self.ranges);
        scan.sense_rays(&mut self.ranges, &hits, &mut self.rng);
        self.state = assemble_state(
            &self.ranges,
            self.odom,
            (self.goal[0], self.goal[1]),
            &lidar,
        );
    }

    /// The real sensor's scan (`scan.beams > 0`): cast, noise, faults, then sector pooling into
    /// the 24 ranges, and the state.
    fn sense_beams(&mut self) {
        let m = self.params.scan;
        self.world.cast_beams(
            self.pose,
            &self.beam_dirs,
            m.range_max,
            &mut self.beams,
            &mut self.beam_hits,
        );
        m.sense_beams(&mut self.beams, &self.beam_hits, &mut self.rng);
        self.ranges = pool_sectors(&self.beams, scan_geometry(&m), &self.params.lidar)
            .expect("EnvParams::validate pooled this geometry");
        self.state = assemble_state(
            &self.ranges,
            self.odom,
            (self.goal[0], self.goal[1]),
            &self.params.lidar,
        );
    }

    /// The last scan's beams as the sensor reports them (invalid returns encoded as
    /// `scan.invalid_value`), beam `k` at [`Env::scan_geometry`]'s angle; empty for the paper's
    /// 24 rays, whose ranges are [`Observation::ranges`].
    pub fn beams(&self) -> &[f32] {
        &self.beams
    }

    /// Where [`Env::beams`] point.
    pub fn scan_geometry(&self) -> ScanGeometry {
        scan_geometry(&self.params.scan)
    }

    fn goal_distance(&self) -> f32 {
        distance_to(self.pose, (self.goal[0], self.goal[1]))
    }

    /// The current observation.
    pub fn observation(&self) -> Observation {
        Observation {
            state: self.state,
            ranges: self.ranges,
            pose: self.pose,
            odom: self.odom,
            goal: (self.goal[0], self.goal[1]),
            time: (self.steps as f64 * self.params.control_period as f64) as f32,
        }
    }

    /// Puts the robot at `pose` (no time passes, nothing else moves) and senses again. Reads noise
    /// from the generator like a step. For tests, pictures and hand-made starts.
    pub fn set_pose(&mut self, pose: Pose) -> Observation {
        self.pose = Pose {
            yaw: wrap_angle(pose.yaw),
            ..pose
        };
        self.odom = self.pose;
        self.world.set_robot_pose(self.pose);
        self.sense();
        self.observation()
    }

    /// Replaces the current goal (m); `d_start` becomes the distance from the robot to it.
    pub fn set_goal(&mut self, goal: (f32, f32)) -> Observation {
        self.goal = [goal.0, goal.1];
        self.d_start = self.goal_distance();
        self.state = assemble_state(&self.ranges, self.odom, goal, &self.params.lidar);
        self.observation()
    }

    /// The scenario.
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    /// The world of this episode: the scenario itself, or a drawn scenario's world of the last
    /// reset's seed (`Scenario::drawn`).
    pub fn world_scenario(&self) -> &Scenario {
        self.episode_world.as_ref().unwrap_or(&self.scenario)
    }

    /// The parameters.
    pub fn params(&self) -> &EnvParams {
        &self.params
    }

    /// The world (colliders, obstacle positions, LIDAR).
    pub fn world(&self) -> &World {
        &self.world
    }

    /// The commands chosen but not yet applied, oldest first: what the wheels follow in the next
    /// `command_latency` periods, before the command chosen now (none without latency).
    pub fn pending_commands(&self) -> impl ExactSizeIterator<Item = WheelCommand> + '_ {
        self.pending.iter().copied()
    }

    /// Distance to the current goal when it was spawned (m), the denominator of `r_d`.
    pub fn d_start(&self) -> f32 {
        self.d_start
    }

    /// Steps taken in this episode.
    pub fn steps(&self) -> u32 {
        self.steps
    }
}

/// The pose after holding body twist (`v` m/s, `w` rad/s) for `dt` s from `pose`: the exact
/// unicycle solution (a circular arc, or a straight line when `w` is 0), computed in f64.
pub fn integrate_unicycle(pose: Pose, v: f32, w: f32, dt: f32) -> Pose {
    let (x, y, yaw) = (pose.x as f64, pose.y as f64, pose.yaw as f64);
    let (v, w, dt) = (v as f64, w as f64, dt as f64);
    let yaw1 = yaw + w * dt;
    let (x1, y1) = if w.abs() < 1e-9 {
        (x + v * dt * yaw.cos(), y + v * dt * yaw.sin())
    } else {
        let r = v / w;
        (
            x + r * (yaw1.sin() - yaw.sin()),
            y - r * (yaw1.cos() - yaw.cos()),
        )
    };
    Pose {
        x: x1 as f32,
        y: y1 as f32,
        yaw: wrap_angle(yaw1 as f32),
    }
}
