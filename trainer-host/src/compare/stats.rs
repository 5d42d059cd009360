//! The statistics of the report: a run's training figures as the paper defines them
//! ([`train_stats`]), the convergence episode ([`convergence_episode`]), mean and sample
//! standard deviation over seeds ([`mean_std`]) and the seed-mean curve ([`mean_curve`]).

use crate::metrics::EpisodeMetrics;
use crate::plot::moving_average;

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

/// The difference of two means with its 95% confidence interval.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Difference {
    /// `mean(a) - mean(b)`.
    pub diff: f64,
    /// Lower end of the 95% interval.
    pub low: f64,
    /// Upper end of the 95% interval.
    pub high: f64,
    /// Welch-Satterthwaite degrees of freedom.
    pub df: f64,
}

impl Difference {
    /// Whether the interval excludes 0: the two means differ beyond the seed spread.
    pub fn resolved(&self) -> bool {
        self.low > 0.0 || self.high < 0.0
    }
}

/// Welch's t interval (95%, two-sided) of `mean(a) - mean(b)` for samples with unequal
/// variances; None unless both have at least two values. Two identical constant samples give a
/// zero-width interval at the difference.
pub fn welch_difference(a: &[f64], b: &[f64]) -> Option<Difference> {
    let (ma, sa) = mean_std(a)?;
    let (mb, sb) = mean_std(b)?;
    let (va, vb) = (sa?.powi(2) / a.len() as f64, sb?.powi(2) / b.len() as f64);
    let diff = ma - mb;
    let se2 = va + vb;
    if se2 == 0.0 {
        return Some(Difference {
            diff,
            low: diff,
            high: diff,
            df: f64::INFINITY,
        });
    }
    let df =
        se2.powi(2) / (va.powi(2) / (a.len() as f64 - 1.0) + vb.powi(2) / (b.len() as f64 - 1.0));
    let half = t_critical_95(df) * se2.sqrt();
    Some(Difference {
        diff,
        low: diff - half,
        high: diff + half,
        df,
    })
}

/// The two-sided 95% critical value of Student's t with `df` degrees of freedom (a table to
/// df 30, then 40, 60, 120 and the normal; linear in `1/df` between entries, which is exact to
/// about 1e-3 in the value).
pub fn t_critical_95(df: f64) -> f64 {
    const TO_30: [f64; 30] = [
        12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160,
        2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056,
        2.052, 2.048, 2.045, 2.042,
    ];
    const BEYOND: [(f64, f64); 4] = [(30.0, 2.042), (40.0, 2.021), (60.0, 2.000), (120.0, 1.980)];
    if df <= 1.0 {
        return TO_30[0];
    }
    if df <= 30.0 {
        let (lo, hi) = (df.floor(), df.ceil());
        let (tl, th) = (TO_30[lo as usize - 1], TO_30[hi as usize - 1]);
        if lo == hi {
            return tl;
        }
        let w = (1.0 / lo - 1.0 / df) / (1.0 / lo - 1.0 / hi);
        return tl + w * (th - tl);
    }
    let mut prev = BEYOND[0];
    for &(d, t) in &BEYOND[1..] {
        if df <= d {
            let w = (1.0 / prev.0 - 1.0 / df) / (1.0 / prev.0 - 1.0 / d);
            return prev.1 + w * (t - prev.1);
        }
        prev = (d, t);
    }
    let w = (1.0 / prev.0 - 1.0 / df) / (1.0 / prev.0);
    prev.1 + w * (1.960 - prev.1)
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

    #[test]
    fn t_critical_values_match_the_table_and_fall_to_the_normal() {
        assert_eq!(t_critical_95(1.0), 12.706);
        assert_eq!(t_critical_95(9.0), 2.262);
        assert!(
            (t_critical_95(9.5) - 2.245).abs() < 2e-3,
            "{}",
            t_critical_95(9.5)
        );
        assert!(
            (t_critical_95(50.0) - 2.009).abs() < 2e-3,
            "{}",
            t_critical_95(50.0)
        );
        assert!((t_critical_95(1e9) - 1.960).abs() < 1e-6);
    }

    /// Welch's interval against a hand computation: a = 1..=5 (mean 3, var 2.5), b = 2, 4, 6, 8
    /// (mean 5, var 20/3): se^2 = 0.5 + 5/3 = 13/6, df = (13/6)^2 / (0.25/4 + (25/9)/3) = 4.749.
    #[test]
    fn welch_difference_by_hand() {
        let d = welch_difference(&[1.0, 2.0, 3.0, 4.0, 5.0], &[2.0, 4.0, 6.0, 8.0]).unwrap();
        assert!((d.diff + 2.0).abs() < 1e-12);
        assert!((d.df - 4.749).abs() < 1e-3, "{}", d.df);
        let half = t_critical_95(d.df) * (13.0f64 / 6.0).sqrt();
        assert!((d.high - (-2.0 + half)).abs() < 1e-12);
        assert!(!d.resolved(), "{d:?}");
        let apart = welch_difference(&[10.0, 11.0, 12.0], &[1.0, 2.0, 3.0]).unwrap();
        assert!(apart.resolved() && apart.low > 0.0, "{apart:?}");
        assert!(welch_difference(&[1.0], &[1.0, 2.0]).is_none());
    }
}
