//! Episodes, written once: the seed of every episode, the loop that runs a controller through one
//! episode, and the figures of a set of episodes (docs/SPEC.md section 7). Training, evaluation,
//! export calibration and the robot on the bus all go through here, so "episode 3 of seed 1" is the
//! same world everywhere.

use policy_core::WheelCommand;
use policy_core::splitmix::{GOLDEN_GAMMA, mix64};

use crate::{Env, Observation, Step};

/// Seed offset of evaluation episodes (kept apart from training seeds): evaluation episode `e` of
/// run seed `s` is [`episode_seed`]`(s ^ EVAL_SEED, e)` ([`eval_episode_seed`]).
pub const EVAL_SEED: u64 = 0xE7A1;

/// The seed of episode `episode`'s environment: SplitMix64's finaliser of
/// `run_seed * GOLDEN_GAMMA + episode + 1` (wrapping).
pub const fn episode_seed(run_seed: u64, episode: u32) -> u64 {
    mix64(
        run_seed
            .wrapping_mul(GOLDEN_GAMMA)
            .wrapping_add(episode as u64 + 1),
    )
}

/// The seed of evaluation episode `episode` of run seed `seed` (`trainer-host eval --seed`,
/// `sim-host robot --seed`).
pub const fn eval_episode_seed(seed: u64, episode: u32) -> u64 {
    episode_seed(seed ^ EVAL_SEED, episode)
}

/// What a controller commands for one control period.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Command {
    /// One of the action table's actions ([`Env::step`]).
    Action(usize),
    /// Wheel speeds, e.g. a command received from the bus ([`Env::step_command`]).
    Wheels(WheelCommand),
}

/// What a rollout shows its observer, in order: the reset observation, then every step.
#[derive(Clone, Copy, Debug)]
pub enum Event<'a> {
    /// The observation after the reset (step 0).
    Reset(&'a Observation),
    /// One step (its observation is the next state).
    Step(&'a Step),
}

impl<'a> Event<'a> {
    /// The observation the controller acts on next: the reset's, or a step's that did not end the
    /// episode (calibration and agreement sets collect these).
    pub fn next_observation(&self) -> Option<&'a Observation> {
        match *self {
            Event::Reset(obs) => Some(obs),
            Event::Step(s) if !(s.terminated || s.truncated) => Some(&s.obs),
            Event::Step(_) => None,
        }
    }
}

/// The outcome of one episode.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EpisodeStats {
    /// Episode index.
    pub episode: u32,
    /// Steps taken.
    pub steps: u32,
    /// Goals reached.
    pub goals: u32,
    /// Ended in a collision.
    pub collision: bool,
    /// Steps since the episode start or the previous goal, summed over the goals reached.
    pub goal_steps: u64,
    /// The steps a straight drive would have taken to each goal reached, summed: the robot's
    /// distance to the goal when it appeared, less the goal radius, over one step's drive at the
    /// action table's speed ([`straight_steps`]).
    pub straight_steps: f64,
    /// Sum of the step rewards.
    pub reward: f64,
}

/// The steps a straight drive at the action table's speed takes from `pose` to within the goal
/// radius of `goal`: what a goal's steps are measured against on an open floor (docs/SPEC.md
/// section 7, the detour).
pub fn straight_steps(
    params: &crate::EnvParams,
    pose: policy_core::frame::Pose,
    goal: (f32, f32),
) -> f64 {
    let distance = f64::from(crate::env::distance_to(pose, goal));
    let step = f64::from(params.actions.linear) * f64::from(params.control_period);
    (distance - f64::from(params.goal_radius)).max(0.0) / step
}

/// Runs episode `episode` from a reset with `seed` until it terminates or is truncated. Each
/// period `controller` picks the command for the current observation; `observer` sees the reset
/// and every step. The first error of either ends the episode and is returned.
pub fn run_episode<E>(
    env: &mut Env,
    episode: u32,
    seed: u64,
    mut controller: impl FnMut(&Observation) -> Result<Command, E>,
    observer: impl FnMut(Event<'_>) -> Result<(), E>,
) -> Result<EpisodeStats, E> {
    run_episode_seeing_world(env, episode, seed, |_, obs| controller(obs), observer)
}

/// [`run_episode`] for a controller that may also read the environment (the world's true
/// obstacle states, the scenario): the oracle of `sim-host baseline`. The robot's own
/// controllers see only the observation.
pub fn run_episode_seeing_world<E>(
    env: &mut Env,
    episode: u32,
    seed: u64,
    mut controller: impl FnMut(&Env, &Observation) -> Result<Command, E>,
    mut observer: impl FnMut(Event<'_>) -> Result<(), E>,
) -> Result<EpisodeStats, E> {
    let mut obs = env.reset(seed);
    observer(Event::Reset(&obs))?;
    let mut stats = EpisodeStats {
        episode,
        ..EpisodeStats::default()
    };
    let mut since_goal = 0u64;
    let mut straight = straight_steps(env.params(), obs.pose, obs.goal);
    loop {
        let step = match controller(env, &obs)? {
            Command::Action(a) => env.step(a),
            Command::Wheels(w) => env.step_command(w),
        };
        observer(Event::Step(&step))?;
        stats.steps += 1;
        since_goal += 1;
        stats.reward += f64::from(step.reward);
        if step.info.goal_reached {
            stats.goals += 1;
            stats.goal_steps += since_goal;
            stats.straight_steps += straight;
            since_goal = 0;
            // The observation after a goal already shows the next one (docs/SPEC.md section 4).
            straight = straight_steps(env.params(), step.obs.pose, step.obs.goal);
        }
        if step.terminated || step.truncated {
            stats.collision = step.info.collision;
            return Ok(stats);
        }
        obs = step.obs;
    }
}

/// Collision-free episodes are counted by goals reached up to this many (more count here too).
pub const GOAL_BINS: usize = 32;

/// A policy is flagged as one that mostly stalls (circles in place, or wanders without reaching
/// its goals) when at least this share of its episodes are collision-free but not completed.
pub const STALL_FLAG_SHARE: f64 = 0.5;

/// The paper's figures over a set of episodes (docs/SPEC.md section 7): success rate = share of
/// episodes without a collision; goals per episode; steps and seconds per goal = mean over the
/// goals reached of the steps since the episode start or the previous goal. Beside them the figures
/// that circling cannot win (circling in place is collision-free, so the success rate alone calls
/// it perfect): the share of *completed* episodes, collision-free with at least N goals
/// (`Scenario::completion_goals`), and of *stalled* ones, collision-free with fewer.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RolloutStats {
    /// Episodes counted.
    pub episodes: u32,
    /// Episodes that ended in a collision.
    pub collisions: u32,
    /// Goals reached in all.
    pub goals: u64,
    /// [`EpisodeStats::goal_steps`] summed.
    pub goal_steps: u64,
    /// [`EpisodeStats::straight_steps`] summed.
    pub straight_steps: f64,
    /// Rewards summed.
    pub reward: f64,
    /// Collision-free episodes by goals reached (`[g]`: exactly g goals; the last bin: that many
    /// or more).
    pub collision_free_by_goals: [u32; GOAL_BINS],
}

impl RolloutStats {
    /// Adds one episode.
    pub fn add(&mut self, e: &EpisodeStats) {
        self.episodes += 1;
        self.collisions += u32::from(e.collision);
        self.goals += u64::from(e.goals);
        self.goal_steps += e.goal_steps;
        self.straight_steps += e.straight_steps;
        self.reward += e.reward;
        if !e.collision {
            self.collision_free_by_goals[(e.goals as usize).min(GOAL_BINS - 1)] += 1;
        }
    }

    /// Share of episodes that are collision-free and reach at least `n` goals (`n` is clamped to
    /// [`GOAL_BINS`] - 1).
    pub fn completion_rate(&self, n: u32) -> f64 {
        let n = (n as usize).min(GOAL_BINS - 1);
        let done: u32 = self.collision_free_by_goals[n..].iter().sum();
        self.per_episode(f64::from(done))
    }

    /// Share of episodes that are collision-free but reach fewer than `n` goals: time spent
    /// circling or wandering.
    pub fn stall_rate(&self, n: u32) -> f64 {
        self.success_rate() - self.completion_rate(n)
    }

    /// Whether the episodes mostly stall ([`STALL_FLAG_SHARE`]).
    pub fn mostly_stalls(&self, n: u32) -> bool {
        self.episodes > 0 && self.stall_rate(n) >= STALL_FLAG_SHARE
    }

    fn per_episode(&self, total: f64) -> f64 {
        total / f64::from(self.episodes.max(1))
    }

    /// Share of episodes without a collision (0 with no episode).
    pub fn success_rate(&self) -> f64 {
        self.per_episode(f64::from(self.episodes - self.collisions))
    }

    /// Goals per episode.
    pub fn goals_per_episode(&self) -> f64 {
        self.per_episode(self.goals as f64)
    }

    /// Mean steps per goal reached (NaN with no goal).
    pub fn steps_per_goal(&self) -> f64 {
        if self.goals == 0 {
            f64::NAN
        } else {
            self.goal_steps as f64 / self.goals as f64
        }
    }

    /// Steps taken to the goals reached over the steps a straight drive would have taken
    /// (NaN with no goal, or none farther than the goal radius).
    pub fn detour(&self) -> f64 {
        if self.goals == 0 || self.straight_steps <= 0.0 {
            f64::NAN
        } else {
            self.goal_steps as f64 / self.straight_steps
        }
    }

    /// Mean episode reward.
    pub fn mean_reward(&self) -> f64 {
        self.per_episode(self.reward)
    }
}

/// The figures of a set of episodes as every report prints them (`trainer-host eval --json`,
/// `sim-host baseline --json`, the robots' `--report`), flattened into each report by serde so
/// that one figure has one name everywhere: rates are shares in 0..=1, a per-goal figure without
/// goals is `null`. Made by [`RolloutStats::figures`] alone, so the steps-per-goal rule and its
/// seconds are written once. `C`, the completion figures, is [`Completion`] wherever figures
/// are measured, and `Option<Completion>` in a stored record that may predate them (a compare
/// run's `compare.json`).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Figures<C = Completion> {
    /// Episodes run.
    pub episodes: u32,
    /// Share of episodes without a collision.
    pub success_rate: f64,
    /// Goals per episode.
    pub goals_per_episode: f64,
    /// Mean steps per goal reached (none with no goal).
    pub steps_per_goal: Option<f64>,
    /// Mean simulated seconds per goal reached: steps per goal x the control period (none with
    /// no goal).
    pub seconds_per_goal: Option<f64>,
    /// Steps to the goals reached over a straight drive's steps to them ([`straight_steps`];
    /// none with no goal). 1 is a straight line at full speed from where each goal appeared.
    /// Absent from records written before it.
    #[serde(default)]
    pub detour: Option<f64>,
    /// Mean episode reward.
    pub mean_reward: f64,
    /// What circling cannot win: completed and stalled episodes.
    #[serde(flatten)]
    pub completion: C,
}

/// The figures that tell reaching goals from circling safely (docs/SPEC.md section 18).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Completion {
    /// The scenario's goals for a completed episode (`Scenario::completion_goals`).
    pub completion_goals: u32,
    /// Share of episodes collision-free with at least `completion_goals` goals.
    pub completion_rate: f64,
    /// Share of episodes collision-free with fewer (circling, wandering).
    pub stall_rate: f64,
    /// Whether that share is the flag's ([`RolloutStats::mostly_stalls`]). Absent from records
    /// written before it (read as false; nothing stored reads it back).
    #[serde(default)]
    pub mostly_stalls: bool,
}

impl From<Figures> for Figures<Option<Completion>> {
    fn from(f: Figures) -> Self {
        Figures {
            episodes: f.episodes,
            success_rate: f.success_rate,
            goals_per_episode: f.goals_per_episode,
            steps_per_goal: f.steps_per_goal,
            seconds_per_goal: f.seconds_per_goal,
            detour: f.detour,
            mean_reward: f.mean_reward,
            completion: Some(f.completion),
        }
    }
}

impl RolloutStats {
    /// The figures of these episodes, for a scenario whose completed episode has
    /// `completion_goals` goals, run at `control_period` seconds a step.
    pub fn figures(&self, completion_goals: u32, control_period: f32) -> Figures {
        let steps_per_goal = Some(self.steps_per_goal()).filter(|s| s.is_finite());
        Figures {
            episodes: self.episodes,
            success_rate: self.success_rate(),
            goals_per_episode: self.goals_per_episode(),
            steps_per_goal,
            seconds_per_goal: steps_per_goal.map(|s| s * f64::from(control_period)),
            detour: Some(self.detour()).filter(|d| d.is_finite()),
            mean_reward: self.mean_reward(),
            completion: Completion {
                completion_goals,
                completion_rate: self.completion_rate(completion_goals),
                stall_rate: self.stall_rate(completion_goals),
                mostly_stalls: self.mostly_stalls(completion_goals),
            },
        }
    }
}

impl<'a> FromIterator<&'a EpisodeStats> for RolloutStats {
    fn from_iter<I: IntoIterator<Item = &'a EpisodeStats>>(iter: I) -> Self {
        let mut s = Self::default();
        iter.into_iter().for_each(|e| s.add(e));
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn episode_seeds_are_splitmix64_of_the_run_seed_and_index() {
        // SplitMix64 of (seed ^ 0xE7A1) and the episode index, computed independently (Python).
        assert_eq!(eval_episode_seed(1, 0), 0xbb12_0e4d_133e_3d64);
        assert_eq!(eval_episode_seed(1, 1), 0xd4ae_ca32_0645_2851);
        assert_eq!(eval_episode_seed(7, 3), episode_seed(7 ^ EVAL_SEED, 3));
    }

    #[test]
    fn stats_follow_the_papers_definitions() {
        let e = |goals, goal_steps, collision| EpisodeStats {
            steps: 500,
            goals,
            goal_steps,
            straight_steps: goal_steps as f64 / 1.25,
            collision,
            reward: 10.0,
            ..EpisodeStats::default()
        };
        let s: RolloutStats = [e(3, 150, false), e(1, 70, true)].iter().collect();
        assert_eq!(s.success_rate(), 0.5);
        assert_eq!(s.goals_per_episode(), 2.0);
        assert_eq!(s.steps_per_goal(), 55.0);
        assert_eq!(s.mean_reward(), 10.0);
        assert_eq!(s.completion_rate(3), 0.5);
        assert_eq!(s.completion_rate(4), 0.0);
        assert_eq!(s.stall_rate(4), 0.5);
        assert!(s.mostly_stalls(4) && !s.mostly_stalls(3));
        // Circling: every episode collision-free, none completed.
        let circling: RolloutStats = [e(0, 0, false), e(0, 0, false)].iter().collect();
        assert_eq!(circling.success_rate(), 1.0);
        assert_eq!(circling.completion_rate(1), 0.0);
        assert!(circling.mostly_stalls(1));
        assert!(RolloutStats::default().steps_per_goal().is_nan());
        let f = s.figures(3, 0.2);
        assert_eq!(
            (f.episodes, f.success_rate, f.goals_per_episode),
            (2, 0.5, 2.0)
        );
        assert_eq!(f.steps_per_goal, Some(55.0));
        assert!((f.seconds_per_goal.unwrap() - 11.0).abs() < 1e-6);
        assert!((f.detour.unwrap() - 1.25).abs() < 1e-12);
        assert_eq!(
            (
                f.completion.completion_goals,
                f.completion.completion_rate,
                f.completion.stall_rate
            ),
            (3, 0.5, 0.0)
        );
        let none = RolloutStats::default().figures(3, 0.2);
        assert_eq!(
            (none.steps_per_goal, none.seconds_per_goal, none.detour),
            (None, None, None)
        );
        assert_eq!(RolloutStats::default().success_rate(), 0.0);
    }

    #[test]
    fn a_straight_drive_is_the_distance_less_the_goal_radius_at_full_speed() {
        let params = crate::EnvParams::default();
        let pose = policy_core::frame::Pose {
            x: 1.0,
            y: -1.0,
            yaw: 2.0,
        };
        // 5 m away: 4.8 m to the goal's circle at 0.15 m/s x 0.2 s = 3 cm a step.
        let steps = straight_steps(&params, pose, (4.0, 3.0));
        assert!((steps - 160.0).abs() < 1e-4, "{steps}");
        assert_eq!(straight_steps(&params, pose, (1.1, -1.0)), 0.0);
    }

    #[test]
    fn a_rollout_counts_the_straight_steps_of_every_goal_it_reaches() {
        let scenario = crate::Scenario::builtin("static").unwrap();
        let mut env = crate::Env::new(scenario, crate::EnvParams::default());
        let straight_ahead = |_: &Observation| Ok::<_, ()>(Command::Action(2));
        let stats = run_episode(&mut env, 0, 1, straight_ahead, |_| Ok(())).unwrap();
        // From the origin facing +x straight to the first goal (0.6, 0): 0.4 m at 3 cm a step;
        // then on into the wall, no second goal.
        assert_eq!((stats.goals, stats.collision), (1, true));
        assert!(
            (stats.straight_steps - 0.4 / 0.03).abs() < 1e-4,
            "{}",
            stats.straight_steps
        );
        assert_eq!(stats.goal_steps, 14);
    }
}
