//! Greedy evaluation of an exported model, through `policy-core`'s int8 runtime (the code the
//! robot runs) or, with `--float`, its f32 reference network.
//!
//! Figures as the paper defines them (docs/SPEC.md section 7): success rate = share of episodes
//! without a collision; goals per episode; steps and seconds per goal = mean over goals reached of
//! the steps since the episode start or the previous goal (seconds = steps x control period).

use std::cell::Cell;
use std::path::{Path, PathBuf};

use firmware_demo::controller::{Controller, ControllerConfig, RxId};
use policy_core::{
    FloatNetwork, HISTORY_STATE_LEN, MOTION_COMMANDS_STATE_LEN, MOTION_STATE_LEN, Model,
    Normalisation, StateLayout,
};
use sim_host::mcap_log::{McapLog, McapLogError, Time, Twist};
use sim_host::robot_frames::period_frames;
use sim_host::rollout::{
    Command, EpisodeStats, Event, Figures, RolloutStats, eval_episode_seed,
    run_episode_seeing_world,
};
use sim_host::ros2_period::{PeriodMessages, period_stamp};
use sim_host::trajectory::{TrajectoryError, TrajectoryWriter};
use sim_host::{Env, Observation};

use crate::export::{read_float_safetensors, safetensors_path};
use crate::input::NetInput;

/// An evaluation that could not run.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum EvalError {
    /// The model (or its float weights) could not be used.
    #[error("{path}: {reason}")]
    Model {
        /// The file.
        path: String,
        /// What is wrong.
        reason: String,
    },
    /// The options contradict each other.
    #[error("eval: {0}")]
    Options(String),
    /// The scenario could not be loaded.
    #[error("scenario: {0}")]
    Scenario(String),
    /// The policy could not act on a state (the model's message).
    #[error("{path}: {reason}")]
    Policy {
        /// The model.
        path: String,
        /// What failed.
        reason: String,
    },
    /// The trajectory file could not be written.
    #[error("{path}: {reason}")]
    Trajectory {
        /// The file.
        path: String,
        /// What failed.
        reason: String,
    },
    /// The MCAP recording could not be written (the message names the file).
    #[error(transparent)]
    Mcap(#[from] McapLogError),
}

/// What to evaluate.
#[derive(Clone, Debug)]
pub struct EvalOptions {
    /// The int8 model file.
    pub model: PathBuf,
    /// Scenario name or path.
    pub scenario: String,
    /// Episodes.
    pub episodes: u32,
    /// Use the f32 network (from the `.safetensors` next to the model) instead of int8.
    pub float: bool,
    /// Seed of the episodes.
    pub seed: u64,
    /// Steps per episode.
    pub max_steps: u32,
    /// The LIDAR (docs/SPEC.md section 22; `ScanModel::PAPER`: the paper's 24 rays).
    pub scan: sim_host::ScanModel,
    /// The drive and odometry (docs/SPEC.md section 22; default: exact).
    pub drive: sim_host::DriveModel,
    /// Where to write trajectories (none: no file).
    pub trajectory: Option<PathBuf>,
    /// Where to record the run as MCAP with ROS 2's message encoding (none: no file): each
    /// period the messages `sim-host ros2-robot` publishes for the observation the policy acts
    /// on (`/tf`, `/goal_pose`, `/odom`, `/scan`) and the world's obstacles (`/obstacles`), then
    /// the command's twist (`/cmd_vel`), stamped `(periods so far + 1) x control period` over the
    /// whole run as the robot stamps them ([`Recording`]).
    pub mcap: Option<PathBuf>,
    /// Run the int8 policy as the robot does over the bus: each observation goes through the CAN
    /// frames `sim-host robot` sends (ranges in mm, odometry, goal) into firmware-demo's
    /// controller, and its wheel command (0.25 mrad/s) drives the world. A bus run of the same
    /// model and seed (lock-step, no missed command) is then the same episodes, step for step.
    /// For a model on the state with motion the controller keeps its history across episodes and
    /// starts it over when the pose jumps (an episode reset), as on the robot; the in-process path
    /// starts it over at every episode (`crate::input`), so the two differ for an episode that
    /// ends within 0.1 m of the next one's start.
    pub bus_codec: bool,
}

/// Which network an evaluation ran.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum EvalPath {
    /// policy-core's integer runtime.
    Int8,
    /// The f32 reference network.
    F32,
    /// The integer runtime behind the CAN frames and firmware-demo's controller.
    Int8BusCodec,
}

impl EvalPath {
    /// `int8`, `f32` or `int8-bus-codec`.
    pub fn name(self) -> &'static str {
        match self {
            EvalPath::Int8 => "int8",
            EvalPath::F32 => "f32",
            EvalPath::Int8BusCodec => "int8-bus-codec",
        }
    }
}

/// The paper's figures for one evaluation; `eval --json` prints it (the figures flattened from
/// [`Figures`], the schema every report shares, beside what was evaluated).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EvalReport {
    /// The model file evaluated.
    pub model: String,
    /// The scenario, as given.
    pub scenario: String,
    /// Seed of the evaluation episodes.
    pub seed: u64,
    /// The episodes' figures (success rate, goals, steps per goal, completion, stalls).
    #[serde(flatten)]
    pub figures: Figures,
    /// Int8, f32 or int8 through the bus codec.
    pub path: EvalPath,
    /// The LIDAR the episodes were sensed with.
    pub scan: sim_host::ScanModel,
    /// The drive and odometry they ran with.
    pub drive: sim_host::DriveModel,
}

impl std::fmt::Display for EvalReport {
    fn fmt(&self, out: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let f = &self.figures;
        write!(
            out,
            "eval/{}: episodes {} success_rate {:.1}% goals/episode {:.2} steps/goal {:.1} \
             s/goal {:.1} reward/episode {:.1} completed(>={}) {:.1}% stalled {:.1}%{}",
            self.path.name(),
            f.episodes,
            100.0 * f.success_rate,
            f.goals_per_episode,
            f.steps_per_goal.unwrap_or(f64::NAN),
            f.seconds_per_goal.unwrap_or(f64::NAN),
            f.mean_reward,
            f.completion.completion_goals,
            100.0 * f.completion.completion_rate,
            100.0 * f.completion.stall_rate,
            if f.completion.mostly_stalls {
                " (mostly stalls: collision-free without its goals)"
            } else {
                ""
            }
        )
    }
}

/// A policy that maps a raw state to an action.
pub enum Policy<'a> {
    /// The int8 runtime.
    Int8(Model<'a>),
    /// The f32 reference on the paper's state.
    Float(Box<FloatNetwork>, Normalisation),
    /// The f32 reference on the state with motion.
    FloatHistory(
        Box<FloatNetwork<HISTORY_STATE_LEN>>,
        Normalisation<HISTORY_STATE_LEN>,
    ),
    /// The f32 reference on the state with others' motion.
    FloatMotion(
        Box<FloatNetwork<MOTION_STATE_LEN>>,
        Normalisation<MOTION_STATE_LEN>,
    ),
    /// The f32 reference on the state with others' motion and the last commands.
    FloatMotionCommands(
        Box<FloatNetwork<MOTION_COMMANDS_STATE_LEN>>,
        Normalisation<MOTION_COMMANDS_STATE_LEN>,
    ),
}

impl Policy<'_> {
    /// The greedy action for a raw state of the policy's layout (anything else is an error).
    pub fn act(&self, state: &[f32]) -> Result<usize, String> {
        let mismatch = |_| format!("a state of {} values for this network", state.len());
        Ok(match self {
            Policy::Int8(model) => model.infer(state).map_err(|e| e.to_string())?.action,
            Policy::Float(net, norm) => net.infer(norm, state.try_into().map_err(mismatch)?).action,
            Policy::FloatHistory(net, norm) => {
                net.infer(norm, state.try_into().map_err(mismatch)?).action
            }
            Policy::FloatMotion(net, norm) => {
                net.infer(norm, state.try_into().map_err(mismatch)?).action
            }
            Policy::FloatMotionCommands(net, norm) => {
                net.infer(norm, state.try_into().map_err(mismatch)?).action
            }
        })
    }
}

fn trajectory_err(path: &Path) -> impl Fn(TrajectoryError) -> EvalError + '_ {
    move |e| EvalError::Trajectory {
        path: path.display().to_string(),
        reason: e.to_string(),
    }
}

/// The firmware's controller run in-process on the frames the robot would send.
struct BusCodec<'a> {
    controller: Controller<Model<'a>>,
    seq: u8,
    now_us: u64,
}

impl<'a> BusCodec<'a> {
    fn new(model: Model<'a>) -> Self {
        Self {
            controller: Controller::new(model, ControllerConfig::default(), 0),
            seq: 0,
            now_us: 0,
        }
    }

    /// Sends one period's frames and returns the command that answers the scan.
    fn command(&mut self, obs: &Observation, goal_id: u8) -> Result<Command, String> {
        let frames = period_frames(obs, self.seq, goal_id)
            .map_err(|e| format!("the robot cannot encode its observation: {e}"))?;
        let mut answer = None;
        for frame in frames {
            let reply = self.controller.on_frame(
                RxId::Standard(frame.id()),
                &frame.encode(),
                false,
                self.now_us,
            );
            if let Some(r) = reply {
                answer = Some(r.command);
            }
        }
        let command = answer.ok_or("the controller did not answer a complete scan")?;
        self.seq = self.seq.wrapping_add(1);
        self.now_us += self.controller.period_us();
        Ok(Command::Wheels(command.wheels()))
    }
}

/// The f32 reference network of `model`'s layout, from the `.safetensors` next to it.
fn float_policy(model: &Path, layout: StateLayout) -> Result<Policy<'static>, EvalError> {
    let st = safetensors_path(model);
    let shown = |reason| EvalError::Model {
        path: st.display().to_string(),
        reason,
    };
    Ok(match layout {
        StateLayout::Paper => {
            let (net, norm) = read_float_safetensors(&st).map_err(shown)?;
            Policy::Float(Box::new(net), norm)
        }
        StateLayout::History => {
            let (net, norm) = read_float_safetensors(&st).map_err(shown)?;
            Policy::FloatHistory(Box::new(net), norm)
        }
        StateLayout::Motion => {
            let (net, norm) = read_float_safetensors(&st).map_err(shown)?;
            Policy::FloatMotion(Box::new(net), norm)
        }
        StateLayout::MotionCommands => {
            let (net, norm) = read_float_safetensors(&st).map_err(shown)?;
            Policy::FloatMotionCommands(Box::new(net), norm)
        }
    })
}

/// Flushes the trajectory file `w` writes to `path`; an error of the last write is the file's.
fn finish_trajectory(
    w: TrajectoryWriter<std::io::BufWriter<std::fs::File>>,
    path: &Path,
) -> Result<(), EvalError> {
    w.finish()
        .map_err(trajectory_err(path))?
        .into_inner()
        .map_err(|e| trajectory_err(path)(e.into_error().into()))?;
    Ok(())
}

/// The world of the evaluation: the scenario with the options' step limit, sensor and drive.
fn eval_env(options: &EvalOptions) -> Result<sim_host::Env, EvalError> {
    let scenario = sim_host::load_scenario(&options.scenario)
        .map_err(|e| EvalError::Scenario(crate::config::one_line(&e.to_string())))?;
    let params = sim_host::EnvParams {
        max_steps: options.max_steps,
        scan: options.scan,
        drive: options.drive,
        ..sim_host::EnvParams::default()
    };
    params.validate().map_err(EvalError::Options)?;
    Ok(sim_host::Env::new(scenario, params))
}

/// The run recorded as MCAP (`eval --mcap`): each period what `sim-host ros2-robot` publishes
/// for the observation the policy acts on, then the command's twist. Period `k` of the run
/// (counted from 1 over all episodes, so stamps only grow) is stamped `k x control period`, the
/// robot's stamps; an episode's last observation, which no one acts on, is not a period (the
/// robot does not publish it either).
struct Recording {
    log: McapLog,
    /// Periods recorded so far.
    periods: u64,
    /// The stamp of the last period.
    stamp: Time,
}

impl Recording {
    /// The messages of the period whose observation is `obs`.
    fn period(&mut self, env: &Env, obs: &Observation) -> Result<(), McapLogError> {
        self.periods += 1;
        self.stamp = period_stamp(self.periods, env.params().control_period);
        let messages = PeriodMessages::of(env, obs, self.stamp, None);
        self.log.period(env, &messages)
    }

    /// The twist of `command`, answering the last period: an action's saturated twist, or the
    /// wheels' (the bus codec's answer).
    fn command(&mut self, env: &Env, command: Command) -> Result<(), McapLogError> {
        let p = env.params();
        let wheels = match command {
            Command::Action(a) => p.robot.command(&p.actions, a),
            Command::Wheels(w) => w,
        };
        let (v, omega) = p.robot.twist(wheels);
        self.log.command(&Twist::planar(v, omega), self.stamp)
    }
}

/// What an evaluation carries from episode to episode: the policy, its inputs and its outputs.
struct Episodes<'a, 'p> {
    options: &'p EvalOptions,
    policy: Policy<'a>,
    bus: Option<BusCodec<'a>>,
    input: NetInput,
    /// The goal frame's id, as `sim-host robot` counts it: bumped on every goal reached.
    goal_id: Cell<u8>,
    trajectory: Option<(
        TrajectoryWriter<std::io::BufWriter<std::fs::File>>,
        &'p Path,
    )>,
    recording: Option<Recording>,
}

impl Episodes<'_, '_> {
    /// Runs episode `episode`.
    fn run(&mut self, env: &mut Env, episode: u32) -> Result<EpisodeStats, EvalError> {
        let run_err = |reason| EvalError::Policy {
            path: self.options.model.display().to_string(),
            reason,
        };
        self.input.reset();
        let (policy, input, goal_id) = (&self.policy, &mut self.input, &self.goal_id);
        let (bus, recording) = (&mut self.bus, &mut self.recording);
        let controller = |env: &Env, obs: &Observation| -> Result<Command, EvalError> {
            if let Some(r) = recording.as_mut() {
                r.period(env, obs)?;
            }
            let command = match bus {
                // The firmware's controller builds the model's state itself, from the frames.
                Some(bus) => bus.command(obs, goal_id.get()).map_err(run_err)?,
                None => {
                    let action = policy.act(input.raw(obs)).map_err(run_err)?;
                    input.record_command(action);
                    Command::Action(action)
                }
            };
            if let Some(r) = recording.as_mut() {
                r.command(env, command)?;
            }
            Ok(command)
        };
        let trajectory = &mut self.trajectory;
        let observer = |event: Event<'_>| {
            if let Event::Step(step) = event
                && step.info.goal_reached
            {
                goal_id.set(goal_id.get().wrapping_add(1));
            }
            match trajectory {
                Some((w, path)) => w.record(episode, event).map_err(trajectory_err(path)),
                None => Ok(()),
            }
        };
        let seed = eval_episode_seed(self.options.seed, episode);
        run_episode_seeing_world(env, episode, seed, controller, observer)
    }

    /// Flushes the trajectory file and finishes the recording.
    fn finish(self) -> Result<(), EvalError> {
        if let Some((w, path)) = self.trajectory {
            finish_trajectory(w, path)?;
        }
        if let Some(r) = self.recording {
            r.log.finish()?;
        }
        Ok(())
    }
}

/// Runs the evaluation.
pub fn eval(options: &EvalOptions) -> Result<EvalReport, EvalError> {
    let model_err = |reason| EvalError::Model {
        path: options.model.display().to_string(),
        reason,
    };
    let bytes = std::fs::read(&options.model).map_err(|e| model_err(e.to_string()))?;
    let model = Model::from_bytes(&bytes)
        .map_err(|e| model_err(format!("not a policy-core model: {e}")))?;
    if options.float && options.bus_codec {
        return Err(EvalError::Options(
            "the bus codec runs the integer model; it cannot be combined with --float".into(),
        ));
    }
    let mut env = eval_env(options)?;
    let period = env.params().control_period;
    let completion_goals = env.scenario().completion_goals;
    let recording = match &options.mcap {
        Some(path) => Some(Recording {
            log: McapLog::create(path)?,
            periods: 0,
            stamp: Time::default(),
        }),
        None => None,
    };
    let trajectory = match &options.trajectory {
        Some(path) => Some((
            TrajectoryWriter::create(path).map_err(trajectory_err(path))?,
            path.as_path(),
        )),
        None => None,
    };
    let mut episodes = Episodes {
        options,
        policy: if options.float {
            float_policy(&options.model, model.layout())?
        } else {
            Policy::Int8(model)
        },
        bus: options.bus_codec.then(|| BusCodec::new(model)),
        input: NetInput::new(model.layout()),
        goal_id: Cell::new(0),
        trajectory,
        recording,
    };
    let mut stats = RolloutStats::default();
    for episode in 0..options.episodes {
        stats.add(&episodes.run(&mut env, episode)?);
    }
    episodes.finish()?;
    Ok(EvalReport {
        model: options.model.display().to_string(),
        scenario: options.scenario.clone(),
        seed: options.seed,
        figures: stats.figures(completion_goals, period),
        path: match (options.float, options.bus_codec) {
            (true, _) => EvalPath::F32,
            (false, true) => EvalPath::Int8BusCodec,
            (false, false) => EvalPath::Int8,
        },
        // What the environment ran with: the scenario's sensor and drive where the options
        // left them at their defaults.
        scan: env.params().scan,
        drive: env.params().drive,
    })
}
