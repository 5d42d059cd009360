//! The one training configuration: every default of docs/SPEC.md section 6 / the paper's Table 2,
//! each field documented with its default and its source. Defaults, then a TOML file (`--config`),
//! then command-line flags, each overriding the one before. The resolved configuration is written
//! to every run directory as `config.toml`.

use std::fmt;

use clap::{ArgMatches, parser::ValueSource};
use serde::{Deserialize, Serialize};

/// The four algorithms of the paper (docs/SPEC.md section 6).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Algo {
    /// DQN: MLP, uniform replay, `r + g(1-d) max q'` (Mnih et al. 2015).
    Dqn,
    /// Duel DQN: dueling network, uniform replay, DQN target (Wang et al. 2016).
    DuelDqn,
    /// PMR-DQN: dueling network, prioritized replay, DQN target (Deguale et al. 2024).
    PmrDqn,
    /// PER-D2MQN: dueling network, prioritized replay, Munchausen target (the paper).
    PerD2mqn,
}

impl Algo {
    /// The name used on the command line and in files.
    pub fn name(self) -> &'static str {
        match self {
            Algo::Dqn => "dqn",
            Algo::DuelDqn => "duel-dqn",
            Algo::PmrDqn => "pmr-dqn",
            Algo::PerD2mqn => "per-d2mqn",
        }
    }
}

impl fmt::Display for Algo {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The TD loss.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum LossKind {
    /// Importance-weighted squared TD error (the paper's Algorithm 1, line 18).
    Mse,
    /// Importance-weighted Huber loss with threshold `huber_delta` (optional, as in Dopamine).
    Huber,
}

/// Which goal the progress shaping measures a step's end against (`crate::shaping`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum ProgressScope {
    /// The goal the step began with: potential-based along each goal's leg, a goal reached
    /// keeps its leg's progress (the first shaped runs, docs/results/generalist/README.md).
    #[default]
    Leg,
    /// The goal the step ends with: on a goal's step the new goal's potential is charged, so the
    /// terms of a whole episode telescope and no optimal policy changes (Ng et al. 1999).
    Episode,
}

impl ProgressScope {
    /// Whether this is the default, which `config.toml` leaves out.
    fn is_leg(&self) -> bool {
        *self == ProgressScope::Leg
    }
}

/// Everything that defines a training run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, clap::Args)]
#[serde(default, deny_unknown_fields)]
pub struct TrainConfig {
    /// Scenario: a builtin (`sim_host::scenario::BUILTIN`) or a path to a scenario TOML.
    /// Default `static`: paper Fig. 7 (a).
    #[arg(long, default_value = "static", help = sim_host::scenario::scenario_help())]
    pub scenario: String,
    /// Algorithm. Default `per-d2mqn`: the paper's method.
    #[arg(long, value_enum, default_value_t = Algo::PerD2mqn)]
    pub algo: Algo,
    /// Training episodes. Default 500: paper Sec. 5.3 (all its curves and tables).
    #[arg(long, default_value_t = 500)]
    pub episodes: u32,
    /// Seed of every random draw (network init, exploration, replay, environment).
    /// Default 1.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Steps after which an episode is truncated (bootstrapped, not terminal).
    /// Default 500: docs/SPEC.md section 4 / ROBOTIS `turtlebot3_dqn`.
    #[arg(long, default_value_t = 500)]
    pub max_steps: u32,
    /// Discount factor gamma. Default 0.99: paper Table 2.
    #[arg(long, default_value_t = 0.99)]
    pub gamma: f64,
    /// Adam learning rate. Default 2.5e-4: paper Table 2.
    #[arg(long, default_value_t = 2.5e-4)]
    pub lr: f64,
    /// Adam epsilon. Default 1e-8: PyTorch's `torch.optim.Adam` default (the paper names none).
    #[arg(long, default_value_t = 1e-8)]
    pub adam_eps: f64,
    /// Minibatch size. Default 64: paper Table 2.
    #[arg(long, default_value_t = 64)]
    pub batch_size: usize,
    /// Replay capacity (transitions). Default 1,000,000: paper Table 2.
    #[arg(long, default_value_t = 1_000_000)]
    pub buffer_size: usize,
    /// Hard target-network copy every this many environment steps. Default 2000: paper Table 2.
    #[arg(long, default_value_t = 2000)]
    pub target_update: u64,
    /// Transitions the buffer must hold before the first gradient step; then one step per
    /// environment step. Default 64 (one batch): docs/SPEC.md section 6.
    #[arg(long, default_value_t = 64)]
    pub learning_starts: usize,
    /// Initial epsilon. Default 1.0: paper Table 2 / ROBOTIS.
    #[arg(long, default_value_t = 1.0)]
    pub epsilon_start: f64,
    /// Epsilon is multiplied by this after every episode. Default 0.99: paper Table 2 / ROBOTIS.
    #[arg(long, default_value_t = 0.99)]
    pub epsilon_decay: f64,
    /// Epsilon floor. Default 0.01: paper Table 2 (ROBOTIS uses 0.05).
    #[arg(long, default_value_t = 0.01)]
    pub epsilon_min: f64,
    /// Prioritized replay exponent alpha. Default 0.6: Schaul et al. 2016 (proportional) /
    /// docs/SPEC.md section 6.
    #[arg(long, default_value_t = 0.6)]
    pub per_alpha: f64,
    /// Initial importance-sampling exponent beta, annealed linearly to `per_beta_end` over the
    /// run. Default 0.4: Schaul et al. 2016 / docs/SPEC.md section 6.
    #[arg(long, default_value_t = 0.4)]
    pub per_beta_start: f64,
    /// Final beta. Default 1.0: Schaul et al. 2016 / docs/SPEC.md section 6.
    #[arg(long, default_value_t = 1.0)]
    pub per_beta_end: f64,
    /// Added to |delta| for a priority. Default 1e-6: OpenAI baselines / docs/SPEC.md section 6.
    #[arg(long, default_value_t = 1e-6)]
    pub per_eps: f64,
    /// Munchausen scaling alpha. Default 0.9: Vieillard et al. 2020 / docs/SPEC.md section 6.
    #[arg(long, default_value_t = 0.9)]
    pub m_alpha: f64,
    /// Munchausen entropy temperature tau. Default 0.03: Vieillard et al. 2020 / docs/SPEC.md
    /// section 6.
    #[arg(long, default_value_t = 0.03)]
    pub m_tau: f64,
    /// Lower clip of the Munchausen bonus `tau log pi`. Default -1: Vieillard et al. 2020 /
    /// docs/SPEC.md section 6.
    #[arg(long, default_value_t = -1.0, allow_negative_numbers = true)]
    pub m_clip: f64,
    /// Multiplier of every reward the learner sees (replay and targets; the metrics keep the
    /// world's reward). Default 1: the paper's rewards (goal +500, collision -1000). With Q near
    /// 800, tau 0.03 makes `softmax(q / tau)` a hard argmax and the Munchausen terms nearly
    /// constant; 0.01 brings the rewards near the scale of Vieillard et al. 2020 (docs/SPEC.md
    /// section 14; the ablation, docs/results/ablation). Scaling by c is tau / c and l0 / c at
    /// scale 1, plus Adam's epsilon and the loss's scale.
    #[arg(long, default_value_t = 1.0)]
    pub reward_scale: f64,
    /// Weight of DQfD's large-margin loss on the run's demonstrations (Hester et al. 2018: the
    /// states `trainer-host imitate` gathered, labelled with the oracle's right answers), added
    /// to every update's TD loss on a batch of them. Default 0: off, the paper's update. Needs a
    /// run folder that `imitate` made (`train --resume` of it).
    #[arg(long, default_value_t = 0.0)]
    pub demo_weight: f64,
    /// Potential-based progress shaping (`crate::shaping`, Ng et al. 1999; docs/SPEC.md section
    /// 14): reward per metre closer to the goal, `k` of `Phi(s) = k (7 - d_g)`; every stored reward
    /// gains `gamma Phi(s') - Phi(s)` before `reward_scale`, `s'` measured to the goal `s`
    /// pursued (potential-based along each goal's leg, not across goals: `crate::shaping`).
    /// Default 0: off, the paper's reward, which `config.toml` leaves out.
    #[arg(long, default_value_t = 0.0)]
    #[serde(skip_serializing_if = "is_zero")]
    pub progress_potential: f64,
    /// What the progress shaping measures a step's end against: `leg` (the goal the step began
    /// with; across goals not potential-based) or `episode` (the goal it ends with: the new
    /// goal's potential charged on a goal's step, potential-based over the whole episode).
    /// Default `leg`, the first shaped runs' term, which `config.toml` leaves out.
    #[arg(long, value_enum, default_value_t = ProgressScope::Leg)]
    #[serde(skip_serializing_if = "ProgressScope::is_leg")]
    pub progress_scope: ProgressScope,
    /// Rewards summed before bootstrapping (n-step returns, `crate::nstep`). Default 1: the
    /// paper's one-step target (Algorithm 1, line 13).
    #[arg(long, default_value_t = 1)]
    pub n_step: u32,
    /// The state the network sees (`policy_core::StateLayout`): `paper` (the 28 values of Eq. 10)
    /// , `history` (those and the range change of 8 LIDAR sectors since the previous period,
    /// 36 values: motion in the state, docs/SPEC.md section 10) or `motion` (those and, per ray,
    /// what it reads against the scan of 4 periods ago carried into the present frame by
    /// odometry: others' motion with the robot's own taken out, 52 values, docs/SPEC.md section
    /// 24) or `motion-commands` (those and the last 4 actions sent, 56 values, section 24.1: the
    /// state that is Markov again under command latency). Default `paper`. Recorded in the model
    /// file.
    #[arg(long = "state", default_value = "paper", value_parser = layout_name::parse)]
    #[serde(with = "layout_name")]
    pub state: policy_core::StateLayout,
    /// TD loss. Default `mse`: the paper's Algorithm 1, line 18.
    #[arg(long, value_enum, default_value_t = LossKind::Mse)]
    pub loss: LossKind,
    /// Huber threshold (with `--loss huber`). Default 1.0: Dopamine / PyTorch `HuberLoss`.
    #[arg(long, default_value_t = 1.0)]
    pub huber_delta: f64,
    /// Write a checkpoint every this many episodes (and always at the end). Default 25.
    #[arg(long, default_value_t = 25)]
    pub checkpoint_every: u32,
    /// libtorch intra-op threads. Default 1: at this network size (batch 64, 11k parameters)
    /// one thread is faster than two, because libtorch's OpenMP workers spin-wait between the
    /// many tiny kernels of an update (see docs/PERFORMANCE.md).
    #[arg(long, default_value_t = 1)]
    pub threads: u32,
    /// The LIDAR (sim-host `ScanModel`, docs/SPEC.md section 22): a preset, `paper` (24 exact
    /// rays), `lds01` or `lds02`, or a TOML inline table (`{ beams = 360, invalid_rate = 0.05
    /// }`). Default `paper`, which `config.toml` leaves out.
    #[arg(long, default_value = "paper", value_parser = sim_host::ScanModel::parse_arg)]
    #[serde(skip_serializing_if = "sim_host::ScanModel::is_paper")]
    pub scan: sim_host::ScanModel,
    /// Command latency, wheel-speed noise and odometry drift (sim-host `DriveModel`, docs/SPEC.md
    /// section 22), a TOML inline table (`{ command_latency = 1 }`). Default `none`, which
    /// `config.toml` leaves out.
    #[arg(long, default_value = "none", value_parser = sim_host::DriveModel::parse_arg)]
    #[serde(skip_serializing_if = "sim_host::DriveModel::is_off")]
    pub drive: sim_host::DriveModel,
}

/// A state layout by its `policy_core::StateLayout::name`, on the command line and in TOML.
mod layout_name {
    use policy_core::StateLayout;
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn parse(name: &str) -> Result<StateLayout, String> {
        StateLayout::from_name(name).ok_or_else(|| {
            let names: Vec<_> = StateLayout::ALL.iter().map(|l| l.name()).collect();
            format!(
                "unknown state layout `{name}` (one of: {})",
                names.join(", ")
            )
        })
    }

    pub fn serialize<S: Serializer>(layout: &StateLayout, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(layout.name())
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<StateLayout, D::Error> {
        let name = String::deserialize(d)?;
        parse(&name).map_err(serde::de::Error::custom)
    }
}

impl Default for TrainConfig {
    fn default() -> Self {
        use clap::Parser;
        #[derive(Parser)]
        struct Defaults {
            #[command(flatten)]
            config: TrainConfig,
        }
        Defaults::parse_from(["defaults"]).config
    }
}

/// A configuration that cannot be used, or a config file that cannot be read.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ConfigError {
    /// A value outside its allowed range.
    #[error("config: {field} = {value} is out of range (allowed: {allowed})")]
    OutOfRange {
        /// The field.
        field: &'static str,
        /// The rejected value.
        value: String,
        /// What is allowed.
        allowed: &'static str,
    },
    /// A sensor or drive option out of range (sim-host's message names the field).
    #[error("config: {message}")]
    Env {
        /// What was wrong.
        message: String,
    },
    /// A TOML file that does not parse into a configuration.
    #[error("config {path}: {message}")]
    Parse {
        /// The file.
        path: String,
        /// What was wrong, on one line.
        message: String,
    },
}

/// `Ok` where `ok`, else [`ConfigError::OutOfRange`] with `field`, its `value` and what is
/// `allowed`.
fn check(
    ok: bool,
    field: &'static str,
    value: impl fmt::Display,
    allowed: &'static str,
) -> Result<(), ConfigError> {
    if ok {
        Ok(())
    } else {
        Err(ConfigError::OutOfRange {
            field,
            value: value.to_string(),
            allowed,
        })
    }
}

/// Whether `x` is 0 (a default that `config.toml` leaves out).
fn is_zero(x: &f64) -> bool {
    *x == 0.0
}

/// Whether `x` is in 0..=1.
fn unit(x: f64) -> bool {
    (0.0..=1.0).contains(&x)
}

impl TrainConfig {
    /// Checks every value against its allowed range.
    pub fn validate(&self) -> Result<(), ConfigError> {
        // In field order: the first value out of range is the one reported.
        self.validate_run_length()?;
        self.validate_optimiser()?;
        self.validate_exploration()?;
        self.validate_priorities()?;
        self.validate_target_and_loss()?;
        self.validate_execution()?;
        self.env_params()
            .validate()
            .map_err(|message| ConfigError::Env { message })?;
        Ok(())
    }

    /// The scenario, the episodes and their length.
    fn validate_run_length(&self) -> Result<(), ConfigError> {
        check(
            !self.scenario.is_empty(),
            "scenario",
            "\"\"",
            "a name or a path",
        )?;
        check(self.episodes >= 1, "episodes", self.episodes, ">= 1")?;
        check(self.max_steps >= 1, "max_steps", self.max_steps, ">= 1")
    }

    /// Discount, Adam, batch, replay capacity, target copies and the learning's start.
    fn validate_optimiser(&self) -> Result<(), ConfigError> {
        check(unit(self.gamma), "gamma", self.gamma, "0..=1")?;
        check(self.lr > 0.0 && self.lr < 1.0, "lr", self.lr, "0 < lr < 1")?;
        check(self.adam_eps > 0.0, "adam_eps", self.adam_eps, "> 0")?;
        check(
            (1..=65_536).contains(&self.batch_size),
            "batch_size",
            self.batch_size,
            "1..=65536",
        )?;
        check(
            self.buffer_size >= self.batch_size && self.buffer_size <= 50_000_000,
            "buffer_size",
            self.buffer_size,
            "batch_size..=50000000",
        )?;
        check(
            self.target_update >= 1,
            "target_update",
            self.target_update,
            ">= 1",
        )?;
        check(
            self.learning_starts >= 1 && self.learning_starts <= self.buffer_size,
            "learning_starts",
            self.learning_starts,
            "1..=buffer_size",
        )
    }

    /// The epsilon-greedy schedule.
    fn validate_exploration(&self) -> Result<(), ConfigError> {
        check(
            unit(self.epsilon_start),
            "epsilon_start",
            self.epsilon_start,
            "0..=1",
        )?;
        check(
            unit(self.epsilon_decay),
            "epsilon_decay",
            self.epsilon_decay,
            "0..=1",
        )?;
        check(
            unit(self.epsilon_min),
            "epsilon_min",
            self.epsilon_min,
            "0..=1",
        )
    }

    /// Prioritized replay's exponents and priority floor.
    fn validate_priorities(&self) -> Result<(), ConfigError> {
        check(
            (0.0..=1.0).contains(&self.per_alpha),
            "per_alpha",
            self.per_alpha,
            "0..=1",
        )?;
        check(
            unit(self.per_beta_start),
            "per_beta_start",
            self.per_beta_start,
            "0..=1",
        )?;
        check(
            unit(self.per_beta_end),
            "per_beta_end",
            self.per_beta_end,
            "0..=1",
        )?;
        check(self.per_eps > 0.0, "per_eps", self.per_eps, "> 0")
    }

    /// The Munchausen target, the rewards' scale, the demonstrations' weight, the shaping,
    /// n-step returns and the Huber threshold.
    fn validate_target_and_loss(&self) -> Result<(), ConfigError> {
        check(unit(self.m_alpha), "m_alpha", self.m_alpha, "0..=1")?;
        check(self.m_tau > 0.0, "m_tau", self.m_tau, "> 0")?;
        check(self.m_clip <= 0.0, "m_clip", self.m_clip, "<= 0")?;
        check(
            self.reward_scale > 0.0 && self.reward_scale <= 1e3,
            "reward_scale",
            self.reward_scale,
            "0 < reward_scale <= 1000",
        )?;
        check(
            self.demo_weight.is_finite() && self.demo_weight >= 0.0,
            "demo_weight",
            self.demo_weight,
            ">= 0",
        )?;
        check(
            self.progress_potential.is_finite() && (0.0..=1e4).contains(&self.progress_potential),
            "progress_potential",
            self.progress_potential,
            "0..=10000 per metre",
        )?;
        check(
            (1..=50).contains(&self.n_step),
            "n_step",
            self.n_step,
            "1..=50",
        )?;
        check(
            self.huber_delta > 0.0,
            "huber_delta",
            self.huber_delta,
            "> 0",
        )
    }

    /// Checkpoint interval and libtorch threads.
    fn validate_execution(&self) -> Result<(), ConfigError> {
        check(
            self.checkpoint_every >= 1,
            "checkpoint_every",
            self.checkpoint_every,
            ">= 1",
        )?;
        check(
            (1..=64).contains(&self.threads),
            "threads",
            self.threads,
            "1..=64",
        )
    }

    /// The simulator's parameters of this configuration: `max_steps`, `scan`, `drive`, the rest
    /// docs/SPEC.md defaults (sections 1, 3, 4).
    pub fn env_params(&self) -> sim_host::EnvParams {
        sim_host::EnvParams {
            max_steps: self.max_steps,
            scan: self.scan,
            drive: self.drive,
            ..sim_host::EnvParams::default()
        }
    }

    /// Parses a TOML configuration (missing fields take their defaults) and validates it.
    pub fn from_toml_str(text: &str, path: &str) -> Result<Self, ConfigError> {
        let config: Self = toml::from_str(text).map_err(|e| ConfigError::Parse {
            path: path.to_owned(),
            message: one_line(&e.to_string()),
        })?;
        config.validate()?;
        Ok(config)
    }

    /// The configuration as TOML.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a TrainConfig always serialises")
    }

    /// `base` with every field that was given explicitly on the command line taken from `cli`
    /// (flags beat the file, the file beats the defaults). `matches` are the matches of the
    /// subcommand that flattened [`TrainConfig`].
    pub fn merge_cli(base: &Self, cli: &Self, matches: &ArgMatches) -> Result<Self, ConfigError> {
        let mut table = toml::Table::try_from(base).expect("config serialises to a table");
        let cli_table = toml::Table::try_from(cli).expect("config serialises to a table");
        // A flag set to its default is left out of `cli_table` (`scan`, `drive`): it still beats
        // the file.
        for id in matches.ids() {
            if matches.value_source(id.as_str()) == Some(ValueSource::CommandLine)
                && !cli_table.contains_key(id.as_str())
            {
                table.remove(id.as_str());
            }
        }
        for (key, value) in cli_table {
            if matches.value_source(&key) == Some(ValueSource::CommandLine) {
                table.insert(key, value);
            }
        }
        let merged: Self = table
            .try_into()
            .map_err(|e: toml::de::Error| ConfigError::Parse {
                path: "command line".into(),
                message: one_line(&e.to_string()),
            })?;
        merged.validate()?;
        Ok(merged)
    }
}

/// The first non-empty line of a multi-line message, trimmed.
pub fn one_line(message: &str) -> String {
    let lines: Vec<&str> = message
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && *l != "|" && !l.starts_with("-->"))
        .collect();
    lines.join(" ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_table_2() {
        let c = TrainConfig::default();
        assert_eq!(c.algo, Algo::PerD2mqn);
        assert_eq!(
            (c.gamma, c.lr, c.batch_size, c.buffer_size),
            (0.99, 2.5e-4, 64, 1_000_000)
        );
        assert_eq!(
            (c.target_update, c.epsilon_decay, c.epsilon_min),
            (2000, 0.99, 0.01)
        );
        assert_eq!((c.m_alpha, c.m_tau, c.m_clip), (0.9, 0.03, -1.0));
        assert_eq!((c.per_alpha, c.per_beta_start, c.per_eps), (0.6, 0.4, 1e-6));
        assert_eq!(c.threads, 1);
        assert_eq!((c.reward_scale, c.n_step), (1.0, 1));
        assert_eq!(c.state, policy_core::StateLayout::Paper);
        c.validate().unwrap();
    }

    #[test]
    fn toml_round_trips_and_fills_defaults() {
        let c = TrainConfig::from_toml_str("episodes = 7\nalgo = \"dqn\"\n", "t.toml").unwrap();
        assert_eq!(c.episodes, 7);
        assert_eq!(c.algo, Algo::Dqn);
        assert_eq!(c.gamma, 0.99);
        let again = TrainConfig::from_toml_str(&c.to_toml(), "again").unwrap();
        assert_eq!(again, c);
    }

    #[test]
    fn bad_values_get_one_line_errors() {
        let e = TrainConfig::from_toml_str("gamma = 1.5\n", "t.toml").unwrap_err();
        assert_eq!(
            e.to_string(),
            "config: gamma = 1.5 is out of range (allowed: 0..=1)"
        );
        let e = TrainConfig::from_toml_str("gamma = \"high\"\n", "t.toml").unwrap_err();
        assert!(!e.to_string().contains('\n'), "{e}");
        assert!(e.to_string().starts_with("config t.toml:"), "{e}");
        let e = TrainConfig::from_toml_str("reward_scale = 0\n", "t.toml").unwrap_err();
        assert_eq!(
            e.to_string(),
            "config: reward_scale = 0 is out of range (allowed: 0 < reward_scale <= 1000)"
        );
        let e = TrainConfig::from_toml_str("progress_potential = -5\n", "t.toml").unwrap_err();
        assert_eq!(
            e.to_string(),
            "config: progress_potential = -5 is out of range (allowed: 0..=10000 per metre)"
        );
        // Off by default, and then left out of config.toml, so earlier runs' files still match.
        let text = toml::to_string(&TrainConfig::default()).unwrap();
        assert!(!text.contains("progress_potential"), "{text}");
        let on = TrainConfig {
            progress_potential: 20.0,
            ..TrainConfig::default()
        };
        assert!(
            toml::to_string(&on)
                .unwrap()
                .contains("progress_potential = 20.0")
        );
        // The scope: `leg` left out like the term it belongs to, `episode` written and read.
        assert!(!text.contains("progress_scope"), "{text}");
        let c = TrainConfig::from_toml_str(
            "progress_potential = 50\nprogress_scope = \"episode\"\n",
            "t.toml",
        )
        .unwrap();
        assert_eq!(c.progress_scope, ProgressScope::Episode);
        assert!(c.to_toml().contains("progress_scope = \"episode\""));
        let e = TrainConfig::from_toml_str("progress_scope = \"goal\"\n", "t.toml").unwrap_err();
        assert!(e.to_string().starts_with("config t.toml:"), "{e}");
        assert!(
            e.to_string().contains("leg") && e.to_string().contains("episode"),
            "{e}"
        );
        let e = TrainConfig::from_toml_str("state = \"scans\"\n", "t.toml").unwrap_err();
        assert!(!e.to_string().contains('\n'), "{e}");
        assert!(
            e.to_string().contains(
                "unknown state layout `scans` (one of: paper, history, motion, motion-commands)"
            ),
            "{e}"
        );
        let c = TrainConfig::from_toml_str("state = \"history\"\n", "t.toml").unwrap();
        assert_eq!(c.state, policy_core::StateLayout::History);
        assert!(c.to_toml().contains("state = \"history\""));
        let e = TrainConfig::from_toml_str("gama = 0.9\n", "t.toml").unwrap_err();
        assert!(e.to_string().contains("gama"), "{e}");
    }

    /// Parses `args` as a subcommand that flattens `TrainConfig`, merged over `base`.
    fn merged(base: &TrainConfig, args: &[&str]) -> Result<TrainConfig, ConfigError> {
        use clap::{CommandFactory, FromArgMatches, Parser};
        #[derive(Parser)]
        struct Cli {
            #[command(flatten)]
            config: TrainConfig,
        }
        let matches =
            Cli::command().get_matches_from(std::iter::once("t").chain(args.iter().copied()));
        let cli = Cli::from_arg_matches(&matches).unwrap().config;
        TrainConfig::merge_cli(base, &cli, &matches)
    }

    #[test]
    fn sensor_and_drive_options_reach_the_simulator_and_the_file() {
        // The paper's sensor and an exact drive are left out of config.toml: old files stay valid
        // and every paper run's file is the same bytes as before the options existed.
        let paper = TrainConfig::default();
        assert!(!paper.to_toml().contains("scan") && !paper.to_toml().contains("drive"));
        let c = merged(
            &paper,
            &["--scan", "lds02", "--drive", "{ command_latency = 1 }"],
        )
        .unwrap();
        assert_eq!(c.env_params().scan, sim_host::ScanModel::LDS02);
        assert_eq!(c.env_params().drive.command_latency, 1);
        let text = c.to_toml();
        assert!(
            text.contains("[scan]") && text.contains("invalid_value = \"nan\""),
            "{text}"
        );
        assert_eq!(TrainConfig::from_toml_str(&text, "t").unwrap(), c);
        // A flag at its default still beats the file.
        let back = merged(&c, &["--scan", "paper", "--drive", "none"]).unwrap();
        assert_eq!(back, paper);
        // Resuming with another sensor names the field.
        let changes = crate::run::changed_fields(&paper, &c);
        let mut names: Vec<_> = changes.iter().map(|f| f.field.as_str()).collect();
        names.sort_unstable();
        assert_eq!(names, ["drive", "scan"]);
        assert!(changes.iter().all(|f| f.from == "(default)"));
        // Bad values: one line naming the field.
        let e = TrainConfig::from_toml_str("scan = \"lds9\"\n", "t.toml").unwrap_err();
        assert!(e.to_string().contains("unknown scan preset"), "{e}");
        let e = TrainConfig::from_toml_str("[drive]\ncommand_latency = 7\n", "t.toml").unwrap_err();
        assert!(e.to_string().contains("drive.command_latency = 7"), "{e}");
    }
}
