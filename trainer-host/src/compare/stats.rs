//! The statistics of the report: a run's training figures as the paper defines them
//! ([`train_stats`]), the convergence episode ([`convergence_episode`]), mean and sample
//! standard deviation over seeds ([`mean_std`]) and the seed-mean curve ([`mean_curve`]).

use crate::plot::moving_average;
use crate::train::EpisodeMetrics;

/// The first episode (1-based) from which the `window`-episode trailing moving average of the
/// reward stays within 10% (of its magnitude) of the final level, the mean of the moving
/// average over the last `min(50, n)` episodes; None if the last point is already outside.
pub fn convergence_episode(rewards: &[f64], window: usize) -> Option<usize> {
    if rewards.is_empty() {
        return None;
    }
    let ma = moving_average(rewards, window);
    let k = ma.len().min(50);
    let level = ma[ma.len() - k..].iter().sum::<f64>() / k as f64;
    let tol = 0.1 * level.abs();
    let mut first = None;
    for (i, v) in ma.iter().enumerate().rev() {
        if (v - level).abs() <= tol {
            first = Some(i + 1);
        } else {
            break;
        }
    }
    first
}

/// The paper's training-time figures of one run, from its `metrics.csv`.
#[derive(Clone, Debug, PartialEq)]
pub struct TrainStats {
    /// Episodes.
    pub episodes: usize,
    /// Share of episodes without a collision.
    pub success_rate: f64,
    /// Goals per episode.
    pub goals_per_episode: f64,
    /// Sum of the steps of the episodes that reached a goal over the goals they reached (None:
    /// no goal).
    pub steps_per_goal: Option<f64>,
    /// Mean episode reward.
    pub mean_reward: f64,
    /// Mean episode reward over the last `min(100, n)` episodes.
    pub mean_reward_last: f64,
    /// [`convergence_episode`].
    pub convergence: Option<usize>,
}

/// [`TrainStats`] of a run's episodes.
pub fn train_stats(rows: &[EpisodeMetrics], window: usize) -> TrainStats {
    let n = rows.len().max(1) as f64;
    let with_goal: Vec<&EpisodeMetrics> = rows.iter().filter(|r| r.goals > 0).collect();
    let goals: u64 = with_goal.iter().map(|r| u64::from(r.goals)).sum();
    let steps: u64 = with_goal.iter().map(|r| u64::from(r.steps)).sum();
    let rewards: Vec<f64> = rows.iter().map(|r| r.reward).collect();
    let last = rows.len().clamp(1, 100);
    TrainStats {
        episodes: rows.len(),
        success_rate: rows.iter().filter(|r| !r.collision).count() as f64 / n,
        goals_per_episode: rows.iter().map(|r| f64::from(r.goals)).sum::<f64>() / n,
        steps_per_goal: (goals > 0).then(|| steps as f64 / goals as f64),
        mean_reward: rewards.iter().sum::<f64>() / n,
        mean_reward_last: rewards[rewards.len().saturating_sub(last)..]
            .iter()
            .sum::<f64>()
            / last as f64,
        convergence: convergence_episode(&rewards, window),
    }
}

/// Mean and sample standard deviation (None with fewer than two values).
pub fn mean_std(values: &[f64]) -> Option<(f64, Option<f64>)> {
    if values.is_empty() {
        return None;
    }
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    let std = (values.len() >= 2)
        .then(|| (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt());
    Some((mean, std))
}

/// Element-wise mean of curves (as long as the shortest).
pub fn mean_curve(curves: &[Vec<f64>]) -> Vec<f64> {
    let n = curves.iter().map(Vec::len).min().unwrap_or(0);
    (0..n)
        .map(|i| curves.iter().map(|c| c[i]).sum::<f64>() / curves.len() as f64)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn convergence_is_where_the_average_enters_the_band_for_good() {
        // Ten episodes at 0, then 100 at 1000: the 5-episode average reaches 900+ at episode 15.
        let mut r = vec![0.0; 10];
        r.extend(std::iter::repeat_n(1000.0, 100));
        assert_eq!(convergence_episode(&r, 5), Some(15));
        // A curve that leaves the band at the end never converged.
        let mut r = vec![1000.0; 100];
        r.extend(std::iter::repeat_n(0.0, 5));
        assert_eq!(convergence_episode(&r, 1), None);
    }

    #[test]
    fn train_stats_follow_the_paper_definitions() {
        let row = |steps, goals, collision| EpisodeMetrics {
            steps,
            reward: 1.0,
            goals,
            collision,
            ..EpisodeMetrics::default()
        };
        let s = train_stats(
            &[
                row(100, 2, true),
                row(500, 3, false),
                row(40, 0, true),
                row(500, 0, false),
            ],
            20,
        );
        assert_eq!(s.success_rate, 0.5);
        assert_eq!(s.goals_per_episode, 5.0 / 4.0);
        assert_eq!(s.steps_per_goal, Some(600.0 / 5.0));
    }

    #[test]
    fn mean_std_is_the_sample_deviation_and_mean_curve_the_shortest() {
        assert_eq!(mean_std(&[]), None);
        assert_eq!(mean_std(&[3.0]), Some((3.0, None)));
        assert_eq!(mean_std(&[1.0, 3.0]), Some((2.0, Some(2f64.sqrt()))));
        assert_eq!(
            mean_curve(&[vec![1.0, 2.0, 3.0], vec![3.0, 4.0]]),
            vec![2.0, 3.0]
        );
    }
}
