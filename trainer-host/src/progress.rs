//! What `train` shows while it runs: a progress bar on a terminal, a plain line every 10 s
//! otherwise (logs, CI), nothing with `--quiet`. Reward and goals are averaged over the last
//! [`ROLLING`] episodes.

use std::io::IsTerminal;
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressStyle};

use crate::metrics::EpisodeMetrics;

/// Episodes over which the progress display averages reward and goals.
pub const ROLLING: usize = 20;

/// How progress is shown.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ProgressMode {
    /// A progress bar on a terminal, periodic plain lines otherwise.
    Auto,
    /// Nothing.
    Quiet,
}

/// The display of one training call.
pub struct Progress {
    bar: Option<ProgressBar>,
    plain: bool,
    last_line: Instant,
    rewards: Vec<f64>,
    goals: Vec<u32>,
    steps_at: (Instant, u64),
}

impl Progress {
    /// Starts at episode `start` of `total`, `steps` environment steps so far.
    pub fn new(mode: ProgressMode, start: u32, total: u32, steps: u64) -> Self {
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

    /// Shows a finished episode (`force`: print the plain line now).
    pub fn episode(&mut self, m: &EpisodeMetrics, total: u32, force: bool) {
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

    /// Ends the bar.
    pub fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish();
        }
    }
}
