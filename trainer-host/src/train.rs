//! Training: the paper's Algorithm 1 ([`train`]), over a run folder that [`crate::run`] owns
//! (its files, its resume rules, its lock).
//!
//! A resume restores the checkpoint exactly (networks, Adam, replay buffer with priorities,
//! generator, counters) and carries on at the next episode; every episode's environment seed
//! depends only on the run seed and the episode index, so the resumed run is the run that was
//! killed.

use std::path::{Path, PathBuf};
use std::time::Instant;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::adam::Adam;
use crate::checkpoint::{
    self, CHECKPOINT_VERSION, CheckpointState, CheckpointTensors, RowsToSave, SEGMENT_ROWS,
};
use crate::config::{ConfigError, TrainConfig};
use crate::input::NetInput;
use crate::learner::{Learner, adam_params};
use crate::metrics::EpisodeMetrics;
use crate::nets::{NetKind, QNet};
use crate::nstep::{NStep, StepEnd};
use crate::progress::{Progress, ProgressMode};
use crate::replay::ReplayState;
use crate::run::{CHECKPOINT_FILE, Checkpoint, OpenMode, RunDir, RunError, read_checkpoint};
use crate::schedules;
use crate::shaping::ProgressShaping;
use crate::timing::{Laps, StepTiming};

/// A training run that could not start or go on.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum TrainError {
    /// A bad configuration value or file.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The scenario could not be loaded.
    #[error("scenario: {0}")]
    Scenario(String),
    /// The run folder refused the start, or one of its files could not be read or written.
    #[error(transparent)]
    Run(#[from] RunError),
    /// `demo_weight` is set but the run folder's demonstrations cannot be used.
    #[error("{0}")]
    Demonstrations(String),
    /// The checkpoint does not fit this configuration's networks.
    #[error(transparent)]
    Checkpoint(#[from] checkpoint::CheckpointError),
    /// The run that `--init-from` names cannot seed this run.
    #[error("--init-from {path}: {reason}")]
    Transfer {
        /// The source run.
        path: String,
        /// Why not.
        reason: String,
    },
}

/// How a run starts.
#[derive(Clone, Debug)]
pub struct TrainOptions {
    /// The run folder.
    pub out: PathBuf,
    /// Which of the run folder's rules apply ([`crate::run`]).
    pub mode: OpenMode,
    /// Start from this run's trained weights (online and target), fresh optimiser and replay;
    /// used only when the run starts (a resumed run already descends from them).
    pub init_from: Option<PathBuf>,
    /// Progress display.
    pub progress: ProgressMode,
}

/// What a finished (or already finished) run reports.
#[derive(Clone, Debug, PartialEq)]
pub struct TrainSummary {
    /// Episodes done in total.
    pub episodes: u32,
    /// Episodes done by this call.
    pub new_episodes: u32,
    /// The checkpoint's episode when this call resumed the run.
    pub resumed_at: Option<u32>,
    /// Environment steps in total.
    pub total_steps: u64,
    /// Training wall time in total, seconds.
    pub wall_s: f64,
    /// Where this call's time went.
    pub timing: StepTiming,
}

/// The environment of a configuration: its scenario and [`TrainConfig::env_params`].
pub fn make_env(config: &TrainConfig) -> Result<sim_host::Env, TrainError> {
    let scenario = sim_host::load_scenario(&config.scenario)
        .map_err(|e| TrainError::Scenario(crate::config::one_line(&e.to_string())))?;
    Ok(sim_host::Env::new(scenario, config.env_params()))
}

/// The online network of a run's latest checkpoint.
pub fn load_online(run: &Path) -> Result<(TrainConfig, QNet), TrainError> {
    let config = crate::run::read_config(run)?;
    let (state, tensors) = read_checkpoint(run)?;
    let inputs = config.state.state_len();
    let net = check_net(run, &state, inputs, &tensors.online)?;
    Ok((config, QNet::from_flat(net, inputs, &tensors.online)))
}

fn check_net(
    run: &Path,
    state: &CheckpointState,
    inputs: usize,
    values: &[f32],
) -> Result<NetKind, TrainError> {
    let corrupt = |reason: String| {
        TrainError::Checkpoint(checkpoint::CheckpointError::Corrupt {
            path: run.join(CHECKPOINT_FILE).display().to_string(),
            reason,
        })
    };
    let net = NetKind::from_name(&state.net)
        .ok_or_else(|| corrupt(format!("unknown network {:?}", state.net)))?;
    if values.len() != net.n_params(inputs) {
        return Err(corrupt(format!(
            "{} parameters for a {} network of {} on {inputs}-value states",
            values.len(),
            state.net,
            net.n_params(inputs)
        )));
    }
    Ok(net)
}

/// Trains `config` into `options.out` (created, resumed or started again by `options.mode`).
/// Returns when the run has all its episodes. Algorithm 1 of the paper: lines 1-2 here, lines
/// 3-20 in [`Episodes::play`].
pub fn train(config: &TrainConfig, options: &TrainOptions) -> Result<TrainSummary, TrainError> {
    config.validate()?;
    tch::set_num_threads(config.threads as i32);
    let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
    let mut learner = Learner::new(config, &mut rng);
    // Checked before the folder is touched, so a refused transfer leaves nothing behind.
    let transfer = match &options.init_from {
        Some(from) => Some(transfer_weights(from, config, &learner)?),
        None => None,
    };
    let mut episodes = Episodes {
        env: make_env(config)?,
        input: NetInput::new(config.state),
        n_step: NStep::new(config.n_step as usize, config.gamma as f32),
        shaping: (config.progress_potential > 0.0).then_some(ProgressShaping {
            per_metre: config.progress_potential as f32,
            gamma: config.gamma as f32,
            scope: config.progress_scope,
        }),
        config,
        total_steps: 0,
    };
    let (run, checkpoint) = RunDir::open(&options.out, config, options.mode)?;
    // The replay segments of the last checkpoint: a save rewrites only the segments written
    // since (crate::checkpoint), `mark` on.
    let (start, wall_before, mut segments) = match checkpoint {
        Some((state, tensors)) => {
            restore(&run, &mut learner, &mut rng, config, &state, &tensors)?;
            episodes.total_steps = state.total_steps;
            (state.episodes_done, state.wall_s, state.replay_segments)
        }
        None => {
            if let Some(online) = transfer {
                learner.online = online;
                learner.sync_target();
            }
            (0, 0.0, Vec::new())
        }
    };
    if config.demo_weight > 0.0 {
        let (states, good) = crate::demonstrations::read(run.path(), config.state.state_len())
            .map_err(TrainError::Demonstrations)?;
        learner.set_demonstrations(states, good, config.demo_weight);
    }
    let mut mark = learner.replay.mark();
    let mut log = run.metrics_log(wall_before)?;
    let total_steps = episodes.total_steps;
    let mut progress = Progress::new(options.progress, start, config.episodes, total_steps);
    let started = Instant::now();
    for episode in start..config.episodes {
        let mut m = episodes.play(episode, &mut learner, &mut rng);
        let mut laps = Laps::start();
        m.wall_s = wall_before + started.elapsed().as_secs_f64();
        log.append(&m)?;
        let done = episode + 1;
        let last = done == config.episodes;
        progress.episode(&m, config.episodes, last);
        if last || done.is_multiple_of(config.checkpoint_every) {
            let (state, tensors) =
                checkpoint_of(config, &learner, &rng, done, m.total_steps, m.wall_s);
            let replay = &learner.replay;
            let written = |slots| replay.written_since(mark, slots);
            let rows = RowsToSave {
                rows: replay.rows(),
                row_len: replay.row_layout().len(),
                segment_rows: SEGMENT_ROWS,
                written: &written,
            };
            segments = run.save_checkpoint(&state, &tensors, &rows, &segments)?;
            mark = replay.mark();
        }
        laps.lap(&mut learner.timing.checkpoint_s);
    }
    progress.finish();
    Ok(TrainSummary {
        episodes: config.episodes.max(start),
        new_episodes: config.episodes.saturating_sub(start),
        resumed_at: run.resumed_at(),
        total_steps: episodes.total_steps,
        wall_s: wall_before + started.elapsed().as_secs_f64(),
        timing: learner.timing,
    })
}

/// The episodes of a run: the world, what the learner sees of it, the n-step buffer, the
/// reward's shaping (none by default) and the step counter.
struct Episodes<'a> {
    config: &'a TrainConfig,
    env: sim_host::Env,
    input: NetInput,
    n_step: NStep,
    shaping: Option<ProgressShaping>,
    total_steps: u64,
}

impl Episodes<'_> {
    /// Plays `episode` epsilon-greedily, storing each transition and taking one gradient step
    /// per environment step (Algorithm 1, lines 3-20). The row's `wall_s` is left to the caller.
    fn play(
        &mut self,
        episode: u32,
        learner: &mut Learner,
        rng: &mut ChaCha8Rng,
    ) -> EpisodeMetrics {
        let config = self.config;
        let epsilon = schedules::epsilon(
            config.epsilon_start,
            config.epsilon_decay,
            config.epsilon_min,
            episode,
        );
        let beta = schedules::beta(
            config.per_beta_start,
            config.per_beta_end,
            f64::from(episode),
            f64::from(config.episodes),
        );
        let mut laps = Laps::start();
        let obs = self
            .env
            .reset(sim_host::rollout::episode_seed(config.seed, episode));
        self.input.reset();
        let mut state = self.input.next(&obs);
        // Where the robot believes it is and the goal it pursues, for the shaping's potential.
        let mut pursuing = (obs.odom, obs.goal);
        laps.lap(&mut learner.timing.reset_s);
        let mut m = EpisodeMetrics {
            episode,
            epsilon,
            beta,
            ..EpisodeMetrics::default()
        };
        let (mut loss_sum, mut td_sum, mut n_updates) = (0.0, 0.0, 0u32);
        loop {
            let action = learner.act(&state, epsilon, rng);
            self.input.record_command(action);
            laps.lap(&mut learner.timing.act_s);
            let step = self.env.step(action);
            laps.lap(&mut learner.timing.env_s);
            let next = self.input.next(&step.obs);
            laps.lap(&mut learner.timing.input_s);
            // A collision is terminal (no bootstrap); the time limit is not.
            let end = if step.terminated {
                StepEnd::Terminal
            } else if step.truncated {
                StepEnd::Truncated
            } else {
                StepEnd::Running
            };
            let mut reward = step.reward;
            if let Some(shaping) = self.shaping {
                reward += shaping.step_term(pursuing, &step.obs, step.terminated);
                pursuing = (step.obs.odom, step.obs.goal);
            }
            let reward = reward * config.reward_scale as f32;
            self.n_step.push(&state, action, reward, &next, end, |t| {
                learner.remember(&t.state, t.action, t.reward, t.discount, &t.next);
            });
            laps.lap(&mut learner.timing.store_s);
            self.total_steps += 1;
            learner.timing.steps += 1;
            if let Some(stats) = learner.update(beta, rng) {
                loss_sum += stats.loss;
                td_sum += stats.mean_abs_td;
                n_updates += 1;
            }
            laps.skip();
            if self.total_steps.is_multiple_of(config.target_update) {
                learner.sync_target();
            }
            laps.lap(&mut learner.timing.sync_s);
            m.reward += f64::from(step.reward);
            m.steps += 1;
            m.goals = step.info.goals;
            if step.terminated || step.truncated {
                m.collision = step.info.collision;
                m.truncated = step.truncated && !step.terminated;
                laps.lap(&mut learner.timing.other_s);
                break;
            }
            state = next;
            laps.lap(&mut learner.timing.other_s);
        }
        m.total_steps = self.total_steps;
        (m.loss, m.abs_td) = if n_updates == 0 {
            (f64::NAN, f64::NAN)
        } else {
            (
                loss_sum / f64::from(n_updates),
                td_sum / f64::from(n_updates),
            )
        };
        m
    }
}

/// The online weights of `from` (knowledge transfer, paper Fig. 12), checked to fit `config`.
fn transfer_weights(
    from: &Path,
    config: &TrainConfig,
    learner: &Learner,
) -> Result<QNet, TrainError> {
    let refuse = |reason: String| TrainError::Transfer {
        path: from.display().to_string(),
        reason,
    };
    let from_state = crate::run::read_config(from)?.state;
    if from_state != config.state {
        return Err(refuse(format!(
            "it was trained on the {from_state} state, this run is on the {} state",
            config.state
        )));
    }
    let (state, tensors) = read_checkpoint(from)?;
    let net = check_net(from, &state, config.state.state_len(), &tensors.online)?;
    if net != learner.spec.net {
        return Err(refuse(format!(
            "its {} network does not fit {} ({})",
            state.net,
            config.algo,
            learner.spec.net.name()
        )));
    }
    Ok(QNet::from_flat(
        net,
        config.state.state_len(),
        &tensors.online,
    ))
}

/// The checkpoint of the learner and generator after `episodes_done` episodes.
pub(crate) fn checkpoint_of(
    config: &TrainConfig,
    learner: &Learner,
    rng: &ChaCha8Rng,
    episodes_done: u32,
    total_steps: u64,
    wall_s: f64,
) -> Checkpoint {
    let (adam_m, adam_v, updates) = learner.adam.state();
    let replay: ReplayState = learner.replay.state_without_rows();
    let state = CheckpointState {
        version: CHECKPOINT_VERSION,
        algo: config.algo.name().into(),
        net: learner.spec.net.name().into(),
        episodes_done,
        total_steps,
        updates,
        rng_seed: rng.get_seed().iter().map(|b| format!("{b:02x}")).collect(),
        rng_stream: rng.get_stream(),
        rng_word_pos: rng.get_word_pos().to_string(),
        replay_next: replay.next,
        replay_max_priority: replay.max_priority,
        wall_s,
        crc: Default::default(),
        replay_segments: Vec::new(),
        segment_rows: 0,
    };
    let tensors = CheckpointTensors {
        online: learner.online.to_vec(),
        target: learner.target.to_vec(),
        adam_m,
        adam_v,
        // Saved from the buffer itself (`RowsToSave`), not copied.
        replay_rows: Vec::new(),
        replay_priorities: replay.priorities,
    };
    (state, tensors)
}

/// Puts the learner and generator back where the checkpoint left them.
fn restore(
    run: &RunDir,
    learner: &mut Learner,
    rng: &mut ChaCha8Rng,
    config: &TrainConfig,
    state: &CheckpointState,
    tensors: &CheckpointTensors,
) -> Result<(), TrainError> {
    let path = run.path().join(CHECKPOINT_FILE).display().to_string();
    let net = check_net(run.path(), state, config.state.state_len(), &tensors.online)?;
    if net != learner.spec.net || state.algo != config.algo.name() {
        return Err(TrainError::Checkpoint(
            checkpoint::CheckpointError::Corrupt {
                path,
                reason: format!(
                    "it holds {} but the config says {}",
                    state.algo, config.algo
                ),
            },
        ));
    }
    restore_state(learner, rng, config, state, tensors).map_err(|reason| {
        TrainError::Checkpoint(checkpoint::CheckpointError::Corrupt { path, reason })
    })
}

fn restore_state(
    learner: &mut Learner,
    rng: &mut ChaCha8Rng,
    config: &TrainConfig,
    state: &CheckpointState,
    tensors: &CheckpointTensors,
) -> Result<(), String> {
    let net = learner.spec.net;
    let inputs = config.state.state_len();
    let n = net.n_params(inputs);
    for (name, v) in [
        ("target", &tensors.target),
        ("adam_m", &tensors.adam_m),
        ("adam_v", &tensors.adam_v),
    ] {
        if v.len() != n {
            return Err(format!("{name} has {} values, expected {n}", v.len()));
        }
    }
    learner.online = QNet::from_flat(net, inputs, &tensors.online);
    learner.target = QNet::from_flat(net, inputs, &tensors.target);
    learner.target.freeze();
    learner.adam = Adam::from_state(
        adam_params(config),
        &tensors.adam_m,
        &tensors.adam_v,
        state.updates,
    );
    learner.replay.restore(&ReplayState {
        rows: tensors.replay_rows.clone(),
        next: state.replay_next,
        priorities: tensors.replay_priorities.clone(),
        max_priority: state.replay_max_priority,
    })?;
    let seed_hex = &state.rng_seed;
    if seed_hex.len() != 64 {
        return Err("rng_seed is not 32 bytes".into());
    }
    let mut seed = [0u8; 32];
    for (i, b) in seed.iter_mut().enumerate() {
        *b = u8::from_str_radix(&seed_hex[2 * i..2 * i + 2], 16)
            .map_err(|_| "rng_seed is not hex".to_string())?;
    }
    let word_pos: u128 = state
        .rng_word_pos
        .parse()
        .map_err(|_| "rng_word_pos is not a number".to_string())?;
    *rng = ChaCha8Rng::from_seed(seed);
    rng.set_stream(state.rng_stream);
    rng.set_word_pos(word_pos);
    Ok(())
}
