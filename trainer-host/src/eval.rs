//! Greedy evaluation of an exported model, through `policy-core`'s int8 runtime (the code the
//! robot runs) or, with `--float`, its f32 reference network.
//!
//! Figures as the paper defines them (SPEC section 7): success rate = share of episodes without a
//! collision; goals per episode; steps and seconds per goal = mean over goals reached of the steps
//! since the episode start or the previous goal (seconds = steps x control period).

use std::io::Write;
use std::path::{Path, PathBuf};

use policy_core::{FloatNetwork, Model, Normalisation, STATE_LEN};

use crate::export::{read_float_safetensors, safetensors_path};
use crate::train::{TrainError, episode_seed};

/// Seed offset of evaluation episodes (kept apart from training seeds).
pub const EVAL_SEED: u64 = 0xE7A1;
/// Columns of the trajectory CSV: sim-host's format (`sim-host render --trajectory` draws it),
/// written with sim-host's own row functions.
pub const TRAJECTORY_HEADER: &str = sim_host::render::TRAJECTORY_HEADER;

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
    /// Where to write trajectories (none: no file).
    pub trajectory: Option<PathBuf>,
}

/// The paper's figures for one evaluation.
#[derive(Clone, Debug, PartialEq)]
pub struct EvalReport {
    /// Episodes run.
    pub episodes: u32,
    /// Share of episodes without a collision.
    pub success_rate: f64,
    /// Goals per episode.
    pub goals_per_episode: f64,
    /// Mean steps per goal reached (NaN with no goal).
    pub steps_per_goal: f64,
    /// Mean simulated seconds per goal reached (NaN with no goal).
    pub seconds_per_goal: f64,
    /// Mean episode reward.
    pub mean_reward: f64,
    /// Int8 or f32.
    pub path: &'static str,
}

impl std::fmt::Display for EvalReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "eval/{}: episodes {} success_rate {:.1}% goals/episode {:.2} steps/goal {:.1} \
             s/goal {:.1} reward/episode {:.1}",
            self.path,
            self.episodes,
            100.0 * self.success_rate,
            self.goals_per_episode,
            self.steps_per_goal,
            self.seconds_per_goal,
            self.mean_reward
        )
    }
}

/// A policy that maps a raw state to an action.
pub enum Policy<'a> {
    /// The int8 runtime.
    Int8(Model<'a>),
    /// The f32 reference.
    Float(Box<FloatNetwork>, Normalisation),
}

impl Policy<'_> {
    /// The greedy action for a raw state.
    pub fn act(&self, state: &[f32; STATE_LEN]) -> usize {
        match self {
            Policy::Int8(model) => model.infer(state).action,
            Policy::Float(net, norm) => net.infer(norm, state).action,
        }
    }
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> TrainError + '_ {
    move |source| TrainError::Io {
        path: path.display().to_string(),
        source,
    }
}

/// Runs the evaluation.
pub fn eval(options: &EvalOptions) -> Result<EvalReport, TrainError> {
    let bytes = std::fs::read(&options.model).map_err(io(&options.model))?;
    let model = Model::from_bytes(&bytes).map_err(|e| TrainError::Run {
        path: options.model.display().to_string(),
        reason: format!("not a policy-core model: {e}"),
    })?;
    let policy = if options.float {
        let st = safetensors_path(&options.model);
        let (net, norm) = read_float_safetensors(&st).map_err(|reason| TrainError::Run {
            path: st.display().to_string(),
            reason,
        })?;
        Policy::Float(Box::new(net), norm)
    } else {
        Policy::Int8(model)
    };
    let scenario = sim_host::load_scenario(&options.scenario)
        .map_err(|e| TrainError::Scenario(crate::config::one_line(&e.to_string())))?;
    let params = sim_host::EnvParams {
        max_steps: options.max_steps,
        ..sim_host::EnvParams::default()
    };
    let period = f64::from(params.control_period);
    let mut env = sim_host::Env::new(scenario, params);
    let mut trajectory = match &options.trajectory {
        Some(path) => {
            let f = std::fs::File::create(path).map_err(io(path))?;
            let mut w = std::io::BufWriter::new(f);
            writeln!(w, "{TRAJECTORY_HEADER}").map_err(io(path))?;
            Some((w, path))
        }
        None => None,
    };
    let (mut collisions, mut goals, mut goal_steps, mut reward) = (0u32, 0u64, 0u64, 0.0f64);
    for episode in 0..options.episodes {
        let mut obs = env.reset(episode_seed(options.seed ^ EVAL_SEED, episode));
        let mut since_goal = 0u64;
        if let Some((w, path)) = &mut trajectory {
            let row = sim_host::render::trajectory_start_row(u64::from(episode), &obs);
            writeln!(w, "{row}").map_err(io(path))?;
        }
        loop {
            let step = env.step(policy.act(&obs.state));
            if let Some((w, path)) = &mut trajectory {
                let row = sim_host::render::trajectory_row(u64::from(episode), &step);
                writeln!(w, "{row}").map_err(io(path))?;
            }
            since_goal += 1;
            reward += f64::from(step.reward);
            if step.info.goal_reached {
                goals += 1;
                goal_steps += since_goal;
                since_goal = 0;
            }
            if step.terminated || step.truncated {
                if step.info.collision {
                    collisions += 1;
                }
                break;
            }
            obs = step.obs;
        }
    }
    if let Some((w, path)) = &mut trajectory {
        w.flush().map_err(io(path))?;
    }
    let n = f64::from(options.episodes.max(1));
    let steps_per_goal = if goals > 0 {
        goal_steps as f64 / goals as f64
    } else {
        f64::NAN
    };
    Ok(EvalReport {
        episodes: options.episodes,
        success_rate: f64::from(options.episodes - collisions) / n,
        goals_per_episode: goals as f64 / n,
        steps_per_goal,
        seconds_per_goal: steps_per_goal * period,
        mean_reward: reward / n,
        path: if options.float { "f32" } else { "int8" },
    })
}
