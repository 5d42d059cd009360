//! The figures of a run of the simulated robot driven from outside (`sim-host robot` on the CAN
//! bus, `sim-host ros2-robot` over ROS 2): per episode, latency, and [`BusFigures`], the JSON of
//! `--report FILE`, whose episode figures are [`Figures`], flattened as in `trainer-host eval
//! --json`.

use std::io::Write;

use crate::Step;
use crate::rollout::{EpisodeStats, Figures, RolloutStats};

/// Prints a step's goal or collision, as both robots log them (`robot/goal: ...`,
/// `robot/collision: ...`); `goals` counts the episode's goals so far. Whether it reached a goal.
pub fn log_step(
    out: &mut impl Write,
    episode: u32,
    step: &Step,
    goals: &mut u32,
) -> std::io::Result<bool> {
    let (step_no, x, y) = (step.info.step, step.info.pose.x, step.info.pose.y);
    if step.info.goal_reached {
        *goals += 1;
        writeln!(
            out,
            "robot/goal: episode {episode} step {step_no} goal {goals} at ({x:.2}, {y:.2})"
        )?;
    }
    if step.info.collision {
        writeln!(
            out,
            "robot/collision: episode {episode} step {step_no} at ({x:.2}, {y:.2})"
        )?;
    }
    Ok(step.info.goal_reached)
}

/// Outcome of one episode.
#[derive(Clone, Debug, PartialEq)]
pub struct EpisodeReport {
    /// Steps, goals, collision, as any rollout counts them.
    pub stats: EpisodeStats,
    /// Periods without an answer (stopped).
    pub missed_commands: u32,
    /// Safety stops the controller sent.
    pub safety_stops: u32,
}

/// Outcome of a run.
#[derive(Clone, Debug, Default)]
pub struct RobotReport {
    /// Per episode.
    pub episodes: Vec<EpisodeReport>,
    /// Microseconds from sending a scan (its last CAN segment) to receiving the command answering it.
    pub latency_us: Vec<u64>,
    /// Control period (s).
    pub control_period: f32,
    /// The scenario's goals for a completed episode (`Scenario::completion_goals`).
    pub completion_goals: u32,
}

/// The figures of a run, as `--report FILE` writes them (JSON). The fields
/// that `trainer-host eval --json` also has keep its names and meanings: rates are shares in
/// 0..=1, a per-goal figure without goals is `null`.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BusFigures {
    /// The scenario, as given.
    pub scenario: String,
    /// Seed of the episodes (`trainer-host eval --seed`'s episodes).
    pub seed: u64,
    /// The episodes' figures, as `trainer-host eval --json` names them.
    #[serde(flatten)]
    pub figures: Figures,
    /// Periods without an answer, over all episodes.
    pub missed_commands: u32,
    /// Safety stops the controller sent, over all episodes.
    pub safety_stops: u32,
    /// Each episode, in order.
    pub per_episode: Vec<BusEpisode>,
    /// Scan-to-command latency (none without an answered scan).
    pub latency_us: Option<Latency>,
}

/// One episode of [`BusFigures`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct BusEpisode {
    /// Steps run.
    pub steps: u32,
    /// Goals reached.
    pub goals: u32,
    /// Whether it ended in a collision.
    pub collision: bool,
    /// Periods without an answer (the robot stopped).
    pub missed_commands: u32,
    /// Safety stops the controller sent.
    pub safety_stops: u32,
}

/// Percentiles of the time from sending a scan's last segment to receiving its wheel command (us,
/// nearest rank).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Latency {
    /// Answered scans.
    pub samples: usize,
    /// Fastest answer.
    pub min: u64,
    /// Median.
    pub median: u64,
    /// 90th percentile.
    pub p90: u64,
    /// 99th percentile.
    pub p99: u64,
    /// Slowest answer.
    pub max: u64,
}

impl RobotReport {
    /// The run's figures, for episodes of `scenario` and run seed `seed`.
    pub fn figures(&self, scenario: &str, seed: u64) -> BusFigures {
        let stats: RolloutStats = self.episodes.iter().map(|e| &e.stats).collect();
        BusFigures {
            scenario: scenario.to_owned(),
            seed,
            figures: stats.figures(self.completion_goals, self.control_period),
            missed_commands: self.episodes.iter().map(|e| e.missed_commands).sum(),
            safety_stops: self.episodes.iter().map(|e| e.safety_stops).sum(),
            per_episode: self
                .episodes
                .iter()
                .map(|e| BusEpisode {
                    steps: e.stats.steps,
                    goals: e.stats.goals,
                    collision: e.stats.collision,
                    missed_commands: e.missed_commands,
                    safety_stops: e.safety_stops,
                })
                .collect(),
            latency_us: self.latency(),
        }
    }

    /// The latency percentiles (`None` without samples).
    pub fn latency(&self) -> Option<Latency> {
        if self.latency_us.is_empty() {
            return None;
        }
        let mut v = self.latency_us.clone();
        v.sort_unstable();
        let q = |p: f64| v[((v.len() - 1) as f64 * p).round() as usize];
        Some(Latency {
            samples: v.len(),
            min: v[0],
            median: q(0.5),
            p90: q(0.9),
            p99: q(0.99),
            max: v[v.len() - 1],
        })
    }
}

impl BusFigures {
    /// One line with the figures of `trainer-host eval` (success rate = share of episodes
    /// without a collision; goals per episode; steps and seconds per goal reached), for people;
    /// `link` names the robot's link (`bus`, `ros2`).
    pub fn summary(&self, link: &str) -> String {
        format!(
            "robot/{link}: episodes {} success_rate {:.1}% goals/episode {:.2} steps/goal {:.1} \
             s/goal {:.1} missed_commands {}",
            self.figures.episodes,
            100.0 * self.figures.success_rate,
            self.figures.goals_per_episode,
            self.figures.steps_per_goal.unwrap_or(f64::NAN),
            self.figures.seconds_per_goal.unwrap_or(f64::NAN),
            self.missed_commands,
        )
    }

    /// Prints [`Self::summary`] and the latency line to `out`, and writes the figures as JSON to
    /// `report` if given: what `sim-host robot` and `ros2-robot` end with.
    pub fn publish(
        &self,
        link: &str,
        out: &mut impl Write,
        report: Option<&std::path::Path>,
    ) -> std::io::Result<()> {
        writeln!(out, "{}", self.summary(link))?;
        if let Some(latency) = self.latency_summary() {
            writeln!(out, "{latency}")?;
        }
        if let Some(path) = report {
            let json = serde_json::to_string_pretty(self).map_err(std::io::Error::other)? + "\n";
            std::fs::write(path, json).map_err(|e| {
                std::io::Error::new(e.kind(), format!("cannot write {}: {e}", path.display()))
            })?;
        }
        Ok(())
    }

    /// The latency percentiles, one line for people (`None` without samples).
    pub fn latency_summary(&self) -> Option<String> {
        let l = self.latency_us?;
        Some(format!(
            "robot/latency: samples {} min {} median {} p90 {} p99 {} max {} us (scan sent -> \
             command received)",
            l.samples, l.min, l.median, l.p90, l.p99, l.max
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn episode(goals: u32, goal_steps: u64, collision: bool) -> EpisodeReport {
        EpisodeReport {
            stats: EpisodeStats {
                steps: 500,
                goals,
                collision,
                goal_steps,
                ..EpisodeStats::default()
            },
            missed_commands: 0,
            safety_stops: 0,
        }
    }

    #[test]
    fn figures_are_trainer_host_evals_and_the_summary_shows_them() {
        let report = RobotReport {
            episodes: vec![episode(3, 150, false), episode(1, 70, true)],
            latency_us: vec![300, 100, 200],
            control_period: 0.2,
            completion_goals: 3,
        };
        struct Config {
            scenario: String,
            seed: u64,
        }
        let config = Config {
            scenario: "static".into(),
            seed: 4,
        };
        let figures = report.figures(&config.scenario, config.seed);
        assert_eq!((figures.scenario.as_str(), figures.seed), ("static", 4));
        let f = &figures.figures;
        assert_eq!(f.episodes, 2);
        assert_eq!(f.success_rate, 0.5);
        assert_eq!(f.goals_per_episode, 2.0);
        // (150 + 70) steps / 4 goals; 0.2 s per step.
        assert_eq!(f.steps_per_goal, Some(55.0));
        assert!((f.seconds_per_goal.unwrap() - 11.0).abs() < 1e-6);
        assert_eq!(
            (f.completion.completion_goals, f.completion.completion_rate),
            (3, 0.5)
        );
        assert_eq!(figures.per_episode[1].goals, 1);
        assert!(figures.per_episode[1].collision);
        let latency = figures.latency_us.unwrap();
        assert_eq!((latency.min, latency.median, latency.max), (100, 200, 300));
        assert_eq!(
            figures.summary("bus"),
            "robot/bus: episodes 2 success_rate 50.0% goals/episode 2.00 steps/goal 55.0 s/goal 11.0 missed_commands 0"
        );
        assert_eq!(
            figures.latency_summary().unwrap(),
            "robot/latency: samples 3 min 100 median 200 p90 300 p99 300 max 300 us (scan sent -> command received)"
        );
        let json = serde_json::to_string(&figures).unwrap();
        assert_eq!(serde_json::from_str::<BusFigures>(&json).unwrap(), figures);
        assert!(json.contains("\"steps_per_goal\":55.0"), "{json}");
        let empty = RobotReport::default().figures(&config.scenario, config.seed);
        assert_eq!(
            (empty.figures.steps_per_goal, empty.latency_us),
            (None, None)
        );
    }
}
