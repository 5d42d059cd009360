//! The training loop (the paper's Algorithm 1), the run directory, metrics and resume.
//!
//! A run directory holds `config.toml` (the resolved [`TrainConfig`]), `metrics.csv` (one row per
//! finished episode, [`EpisodeMetrics`]), the same rows as TensorBoard scalars
//! (`events.out.tfevents.*`, [`crate::tensorboard`]) and `checkpoint.safetensors`
//! ([`crate::checkpoint`]).
//! A resume restores the checkpoint exactly (networks, Adam, replay buffer with priorities,
//! generator, counters), drops any metrics rows written after it (and a torn last line), and
//! carries on at the next episode; every episode's environment seed depends only on the run seed
//! and the episode index, so the resumed run is the run that was killed.

use std::fs;
use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressStyle};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::adam::Adam;
use crate::checkpoint::{
    self, CHECKPOINT_FILE, CHECKPOINT_VERSION, CheckpointState, CheckpointTensors,
};
use crate::config::{ConfigError, TrainConfig};
use crate::csvio;
use crate::learner::{Learner, adam_params};
use crate::nets::{NetKind, QNet};
use crate::nstep::{NStep, StepEnd};
use crate::replay::ReplayState;
use crate::schedules;
use crate::tensorboard::{EventFileWriter, TensorBoardError};

/// Name of the resolved configuration in a run directory.
pub const CONFIG_FILE: &str = "config.toml";
/// Name of the metrics file in a run directory.
pub const METRICS_FILE: &str = "metrics.csv";
/// Episodes over which the progress display averages reward and goals.
pub const ROLLING: usize = 20;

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
    /// The checkpoint could not be read or written.
    #[error(transparent)]
    Checkpoint(#[from] checkpoint::CheckpointError),
    /// The TensorBoard event file could not be written.
    #[error(transparent)]
    TensorBoard(#[from] TensorBoardError),
    /// The run directory is not in the state the command needs.
    #[error("run {path}: {reason}")]
    Run {
        /// The run directory.
        path: String,
        /// What is wrong.
        reason: String,
    },
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The error.
        source: std::io::Error,
    },
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> TrainError + '_ {
    move |source| TrainError::Io {
        path: path.display().to_string(),
        source,
    }
}

/// How progress is shown.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ProgressMode {
    /// A progress bar on a terminal, periodic plain lines otherwise.
    Auto,
    /// Nothing.
    Quiet,
}

/// How a run starts.
#[derive(Clone, Debug)]
pub struct TrainOptions {
    /// The run directory.
    pub out: PathBuf,
    /// Continue the run in `out` from its checkpoint.
    pub resume: bool,
    /// Start from this run's trained weights (online and target), fresh optimiser and replay.
    pub init_from: Option<PathBuf>,
    /// Progress display.
    pub progress: ProgressMode,
}

/// One finished episode: a row of `metrics.csv`, the file's one schema (written by [`train`],
/// read by [`read_metrics`], [`repair_metrics`], `plot` and `compare`). Columns in field order,
/// named by the `rename`s (grouped by prefix); floats with the decimals given.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EpisodeMetrics {
    /// Episode index (0-based).
    pub episode: u32,
    /// Steps in the episode.
    #[serde(rename = "train/steps")]
    pub steps: u32,
    /// Environment steps so far.
    #[serde(rename = "train/total_steps")]
    pub total_steps: u64,
    /// Sum of rewards.
    #[serde(rename = "train/reward", serialize_with = "csvio::fixed::<4, _>")]
    pub reward: f64,
    /// Goals reached.
    #[serde(rename = "train/goals")]
    pub goals: u32,
    /// Ended by a collision.
    #[serde(rename = "train/collision", with = "csvio::bit")]
    pub collision: bool,
    /// Ended by the time limit.
    #[serde(rename = "train/truncated", with = "csvio::bit")]
    pub truncated: bool,
    /// Epsilon used.
    #[serde(rename = "train/epsilon", serialize_with = "csvio::fixed::<6, _>")]
    pub epsilon: f64,
    /// PER beta used.
    #[serde(rename = "train/beta", serialize_with = "csvio::fixed::<6, _>")]
    pub beta: f64,
    /// Mean loss over the episode's updates (NaN when none).
    #[serde(rename = "loss/mean", serialize_with = "csvio::fixed::<6, _>")]
    pub loss: f64,
    /// Mean |delta| over the episode's updates (NaN when none).
    #[serde(rename = "loss/abs_td", serialize_with = "csvio::fixed::<6, _>")]
    pub abs_td: f64,
    /// Training wall time when the episode ended, seconds (cumulative over resumes).
    #[serde(rename = "time/wall_s", serialize_with = "csvio::fixed::<3, _>")]
    pub wall_s: f64,
}

/// Reads a run's `metrics.csv`: its episodes, in order.
pub fn read_metrics(run: &Path) -> Result<Vec<EpisodeMetrics>, TrainError> {
    let path = run.join(METRICS_FILE);
    csvio::read(&path).map_err(|e| TrainError::Run {
        path: path.display().to_string(),
        reason: crate::config::one_line(&e.to_string()),
    })
}

/// What a finished (or already finished) run reports.
#[derive(Clone, Debug, PartialEq)]
pub struct TrainSummary {
    /// Episodes done in total.
    pub episodes: u32,
    /// Episodes done by this call.
    pub new_episodes: u32,
    /// Environment steps in total.
    pub total_steps: u64,
    /// Training wall time in total, seconds.
    pub wall_s: f64,
}

/// The environment of a configuration: its scenario, `max_steps`, the rest SPEC defaults.
pub fn make_env(config: &TrainConfig) -> Result<sim_host::Env, TrainError> {
    let scenario = sim_host::load_scenario(&config.scenario)
        .map_err(|e| TrainError::Scenario(crate::config::one_line(&e.to_string())))?;
    let params = sim_host::EnvParams {
        max_steps: config.max_steps,
        ..sim_host::EnvParams::default()
    };
    Ok(sim_host::Env::new(scenario, params))
}

/// Reads a run's resolved configuration.
pub fn read_run_config(run: &Path) -> Result<TrainConfig, TrainError> {
    let path = run.join(CONFIG_FILE);
    if !run.is_dir() {
        return Err(TrainError::Run {
            path: run.display().to_string(),
            reason: "no such run directory".into(),
        });
    }
    let text = fs::read_to_string(&path).map_err(io_err(&path))?;
    Ok(TrainConfig::from_toml_str(
        &text,
        &path.display().to_string(),
    )?)
}

/// Reads a run's latest checkpoint, checking it belongs to `config`'s algorithm.
pub fn read_checkpoint(run: &Path) -> Result<(CheckpointState, CheckpointTensors), TrainError> {
    let path = run.join(CHECKPOINT_FILE);
    if !path.exists() {
        return Err(TrainError::Run {
            path: run.display().to_string(),
            reason: format!("no {CHECKPOINT_FILE} (was it ever trained?)"),
        });
    }
    Ok(checkpoint::load(&path)?)
}

/// The online network of a run's latest checkpoint.
pub fn load_online(run: &Path) -> Result<(TrainConfig, QNet), TrainError> {
    let config = read_run_config(run)?;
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

struct Progress {
    bar: Option<ProgressBar>,
    plain: bool,
    last_line: Instant,
    rewards: Vec<f64>,
    goals: Vec<u32>,
    steps_at: (Instant, u64),
}

impl Progress {
    fn new(mode: ProgressMode, start: u32, total: u32, steps: u64) -> Self {
        let tty = std::io::stderr().is_terminal();
        let bar = (mode == ProgressMode::Auto && tty).then(|| {
            let bar = ProgressBar::new(u64::from(total));
            bar.set_style(
                ProgressStyle::with_template(
                    "{elapsed_precise} [{bar:30}] ep {pos}/{len} ETA {eta} {msg}",
                )
                .expect("template parses")
                .progress_chars("=> "),
            );
            bar.set_position(u64::from(start));
            bar
        });
        Self {
            bar,
            plain: mode == ProgressMode::Auto && !tty,
            last_line: Instant::now() - Duration::from_secs(3600),
            rewards: Vec::new(),
            goals: Vec::new(),
            steps_at: (Instant::now(), steps),
        }
    }

    fn episode(&mut self, m: &EpisodeMetrics, total: u32, force: bool) {
        self.rewards.push(m.reward);
        self.goals.push(m.goals);
        if self.bar.is_none() && !self.plain {
            return;
        }
        let k = self.rewards.len().min(ROLLING);
        let reward = self.rewards[self.rewards.len() - k..].iter().sum::<f64>() / k as f64;
        let goals = self.goals[self.goals.len() - k..].iter().sum::<u32>() as f64 / k as f64;
        let (t0, s0) = self.steps_at;
        let rate = (m.total_steps - s0) as f64 / t0.elapsed().as_secs_f64().max(1e-9);
        let msg = format!(
            "reward {reward:.0} goals/ep {goals:.2} eps {:.3} {rate:.0} steps/s",
            m.epsilon
        );
        if let Some(bar) = &self.bar {
            bar.set_position(u64::from(m.episode + 1));
            bar.set_message(msg);
        } else if force || self.last_line.elapsed() >= Duration::from_secs(10) {
            eprintln!("[train] episode {}/{total} {msg}", m.episode + 1);
            self.last_line = Instant::now();
            self.steps_at = (Instant::now(), m.total_steps);
        }
    }

    fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish();
        }
    }
}

/// Keeps the header and the rows of episodes before `episodes_done` that are whole lines of
/// [`EpisodeMetrics`], byte for byte, dropping later rows (episodes that will be run again) and a
/// torn last line.
pub fn repair_metrics(path: &Path, episodes_done: u32) -> Result<(), TrainError> {
    let text = match fs::read(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Vec::new(),
        Err(e) => return Err(io_err(path)(e)),
    };
    let mut reader = csv::Reader::from_reader(text.as_slice());
    let headers = reader.headers().cloned().unwrap_or_default();
    let start = reader.position().byte() as usize;
    let (mut end, mut expected) = (start, 0u32);
    let mut record = csv::StringRecord::new();
    while expected < episodes_done && matches!(reader.read_record(&mut record), Ok(true)) {
        let next = reader.position().byte() as usize;
        let row = record.deserialize::<EpisodeMetrics>(Some(&headers));
        // A row without its line end is torn (a kill mid-write), whatever it parses to.
        if !text[..next].ends_with(b"\n") || row.map(|r| r.episode).ok() != Some(expected) {
            break;
        }
        (end, expected) = (next, expected + 1);
    }
    let mut out = csvio::header::<EpisodeMetrics>();
    out.extend_from_slice(&text[start..end]);
    if expected != episodes_done {
        return Err(TrainError::Run {
            path: path.display().to_string(),
            reason: format!(
                "metrics.csv holds {expected} whole rows but the checkpoint is at episode \
                 {episodes_done}"
            ),
        });
    }
    checkpoint::write_atomically(path, &out).map_err(io_err(path))
}

/// Trains `config` into `options.out` (or resumes it). Returns when the run has all its
/// episodes.
pub fn train(config: &TrainConfig, options: &TrainOptions) -> Result<TrainSummary, TrainError> {
    config.validate()?;
    tch::set_num_threads(config.threads as i32);
    let out = &options.out;
    let shown = out.display().to_string();
    let ckpt_path = out.join(CHECKPOINT_FILE);
    let metrics_path = out.join(METRICS_FILE);
    let mut env = make_env(config)?;
    let mut input = crate::input::NetInput::new(config.state);

    let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
    let mut learner = Learner::new(config, &mut rng);
    let mut episodes_done = 0u32;
    let mut total_steps = 0u64;
    let mut wall_before = 0.0f64;

    if options.resume {
        if !ckpt_path.exists() {
            return Err(TrainError::Run {
                path: shown,
                reason: format!("nothing to resume: no {CHECKPOINT_FILE}"),
            });
        }
        let (state, tensors) = checkpoint::load(&ckpt_path)?;
        let net = check_net(out, &state, config.state.state_len(), &tensors.online)?;
        if net != learner.spec.net || state.algo != config.algo.name() {
            return Err(TrainError::Run {
                path: shown,
                reason: format!(
                    "checkpoint is {} but the config says {}",
                    state.algo, config.algo
                ),
            });
        }
        restore(&mut learner, &mut rng, config, &state, &tensors).map_err(|reason| {
            TrainError::Checkpoint(checkpoint::CheckpointError::Corrupt {
                path: ckpt_path.display().to_string(),
                reason,
            })
        })?;
        episodes_done = state.episodes_done;
        total_steps = state.total_steps;
        wall_before = state.wall_s;
        repair_metrics(&metrics_path, episodes_done)?;
    } else {
        if ckpt_path.exists() || metrics_path.exists() {
            return Err(TrainError::Run {
                path: shown,
                reason: "already holds a run: pass --resume to continue it, or choose another \
                         --out"
                    .into(),
            });
        }
        if let Some(from) = &options.init_from {
            // Knowledge transfer (paper Fig. 12): the other run's weights, fresh Adam and replay.
            let from_state = read_run_config(from)?.state;
            if from_state != config.state {
                return Err(TrainError::Run {
                    path: from.display().to_string(),
                    reason: format!(
                        "it was trained on the {from_state} state, this run is on the {} state",
                        config.state
                    ),
                });
            }
            let (state, tensors) = read_checkpoint(from)?;
            let net = check_net(from, &state, config.state.state_len(), &tensors.online)?;
            if net != learner.spec.net {
                return Err(TrainError::Run {
                    path: from.display().to_string(),
                    reason: format!(
                        "its {} network does not fit {} ({})",
                        state.net,
                        config.algo,
                        learner.spec.net.name()
                    ),
                });
            }
            learner.online = QNet::from_flat(net, config.state.state_len(), &tensors.online);
            learner.sync_target();
        }
        fs::create_dir_all(out).map_err(io_err(out))?;
        let cfg_path = out.join(CONFIG_FILE);
        checkpoint::write_atomically(&cfg_path, config.to_toml().as_bytes())
            .map_err(io_err(&cfg_path))?;
        checkpoint::write_atomically(&metrics_path, &csvio::header::<EpisodeMetrics>())
            .map_err(io_err(&metrics_path))?;
    }

    // The event file holds the rows metrics.csv kept (none for a new run), then the new ones.
    let kept = if options.resume {
        read_metrics(out)?
    } else {
        Vec::new()
    };
    let mut events = EventFileWriter::create(out, &kept, wall_before)?;
    let machines = out.join(crate::machine::MACHINES_FILE);
    crate::machine::record(out, episodes_done).map_err(io_err(&machines))?;
    let started = Instant::now();
    let start_episode = episodes_done;
    let mut metrics_file = fs::OpenOptions::new()
        .append(true)
        .open(&metrics_path)
        .map_err(io_err(&metrics_path))?;
    let mut progress = Progress::new(
        options.progress,
        start_episode,
        config.episodes,
        total_steps,
    );
    let gamma = config.gamma as f32;
    let reward_scale = config.reward_scale as f32;
    let mut n_step = NStep::new(config.n_step as usize, gamma);

    for episode in start_episode..config.episodes {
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
        let obs = env.reset(sim_host::rollout::episode_seed(config.seed, episode));
        input.reset();
        let mut state = input.next(&obs);
        let mut m = EpisodeMetrics {
            episode,
            epsilon,
            beta,
            ..EpisodeMetrics::default()
        };
        let (mut loss_sum, mut td_sum, mut n_updates) = (0.0, 0.0, 0u32);
        loop {
            let action = learner.act(&state, epsilon, &mut rng);
            let step = env.step(action);
            let next = input.next(&step.obs);
            // A collision is terminal (no bootstrap); the time limit is not.
            let end = if step.terminated {
                StepEnd::Terminal
            } else if step.truncated {
                StepEnd::Truncated
            } else {
                StepEnd::Running
            };
            let reward = step.reward * reward_scale;
            n_step.push(&state, action, reward, &next, end, |t| {
                learner.remember(&t.state, t.action, t.reward, t.discount, &t.next);
            });
            total_steps += 1;
            if let Some(stats) = learner.update(beta, &mut rng) {
                loss_sum += stats.loss;
                td_sum += stats.mean_abs_td;
                n_updates += 1;
            }
            if total_steps.is_multiple_of(config.target_update) {
                learner.sync_target();
            }
            m.reward += f64::from(step.reward);
            m.steps += 1;
            m.goals = step.info.goals;
            if step.terminated || step.truncated {
                m.collision = step.info.collision;
                m.truncated = step.truncated && !step.terminated;
                break;
            }
            state = next;
        }
        m.total_steps = total_steps;
        m.loss = loss_sum / f64::from(n_updates.max(1));
        m.abs_td = td_sum / f64::from(n_updates.max(1));
        if n_updates == 0 {
            m.loss = f64::NAN;
            m.abs_td = f64::NAN;
        }
        let wall_s = wall_before + started.elapsed().as_secs_f64();
        m.wall_s = wall_s;
        // One write per row: a kill leaves at most one torn last line, which resume drops.
        metrics_file
            .write_all(&csvio::rows([&m]))
            .map_err(io_err(&metrics_path))?;
        events.append(&m)?;
        episodes_done = episode + 1;
        let last = episodes_done == config.episodes;
        progress.episode(&m, config.episodes, last);
        if last || episodes_done.is_multiple_of(config.checkpoint_every) {
            metrics_file.flush().map_err(io_err(&metrics_path))?;
            save_checkpoint(
                &ckpt_path,
                config,
                &learner,
                &rng,
                episodes_done,
                total_steps,
                wall_s,
            )?;
        }
    }
    progress.finish();
    Ok(TrainSummary {
        episodes: episodes_done,
        new_episodes: episodes_done - start_episode,
        total_steps,
        wall_s: wall_before + started.elapsed().as_secs_f64(),
    })
}

fn save_checkpoint(
    path: &Path,
    config: &TrainConfig,
    learner: &Learner,
    rng: &ChaCha8Rng,
    episodes_done: u32,
    total_steps: u64,
    wall_s: f64,
) -> Result<(), TrainError> {
    let (adam_m, adam_v, updates) = learner.adam.state();
    let replay: ReplayState = learner.replay.state();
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
    };
    let tensors = CheckpointTensors {
        online: learner.online.to_vec(),
        target: learner.target.to_vec(),
        adam_m,
        adam_v,
        replay_rows: replay.rows,
        replay_priorities: replay.priorities,
    };
    Ok(checkpoint::save(path, &state, &tensors)?)
}

fn restore(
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

#[cfg(test)]
mod tests {
    use super::*;

    fn episode(episode: u32) -> EpisodeMetrics {
        EpisodeMetrics {
            episode,
            steps: 89,
            total_steps: 89 + u64::from(episode),
            reward: -776.51606,
            goals: 1,
            collision: true,
            truncated: false,
            epsilon: 0.99,
            beta: 0.4,
            loss: 3040.2177824,
            abs_td: 10.9209181,
            wall_s: 0.0161,
        }
    }

    #[test]
    fn metrics_csv_bytes_and_round_trip() {
        let rows = [
            episode(0),
            EpisodeMetrics {
                loss: f64::NAN,
                abs_td: f64::NAN,
                collision: false,
                truncated: true,
                ..episode(1)
            },
        ];
        let bytes = csvio::file(&rows);
        assert_eq!(
            String::from_utf8(bytes.clone()).unwrap(),
            "episode,train/steps,train/total_steps,train/reward,train/goals,train/collision,\
             train/truncated,train/epsilon,train/beta,loss/mean,loss/abs_td,time/wall_s\n\
             0,89,89,-776.5161,1,1,0,0.990000,0.400000,3040.217782,10.920918,0.016\n\
             1,89,90,-776.5161,1,0,1,0.990000,0.400000,NaN,NaN,0.016\n"
        );
        let dir = std::env::temp_dir().join(format!("metrics-csv-{}", std::process::id()));
        fs::create_dir_all(&dir).unwrap();
        fs::write(dir.join(METRICS_FILE), &bytes).unwrap();
        let back = read_metrics(&dir).unwrap();
        // What was written, read and written again, is the same bytes.
        assert_eq!(csvio::file(&back), bytes);
        assert_eq!((back[0].reward, back[0].wall_s), (-776.5161, 0.016));
        assert!(back[1].loss.is_nan() && back[1].truncated && !back[1].collision);

        // A resume at episode 1 keeps row 0 as it was and drops row 1 and a torn line.
        let mut torn = bytes.clone();
        torn.extend_from_slice(b"2,17,");
        fs::write(dir.join(METRICS_FILE), &torn).unwrap();
        repair_metrics(&dir.join(METRICS_FILE), 1).unwrap();
        assert_eq!(
            fs::read(dir.join(METRICS_FILE)).unwrap(),
            csvio::file(&rows[..1])
        );
        // A last row without its line end is torn even when every column parses.
        let whole = csvio::file(&rows);
        fs::write(dir.join(METRICS_FILE), &whole[..whole.len() - 1]).unwrap();
        let e = repair_metrics(&dir.join(METRICS_FILE), 2).unwrap_err();
        assert!(e.to_string().contains("holds 1 whole rows"), "{e}");
        fs::remove_dir_all(&dir).unwrap();
    }
}
