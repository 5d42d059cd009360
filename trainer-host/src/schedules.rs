//! Exploration and importance-sampling schedules (docs/SPEC.md section 6).

/// Epsilon for episode `episode` (0-based): `max(start * decay^episode, floor)`, i.e. epsilon
/// starts at `start` and is multiplied by `decay` after every episode until it reaches `floor`
/// (paper Table 2: 1.0, x0.99, 0.01; ROBOTIS `turtlebot3_dqn` floors at 0.05).
pub fn epsilon(start: f64, decay: f64, floor: f64, episode: u32) -> f64 {
    (start * decay.powi(episode as i32)).max(floor)
}

/// Beta of prioritized replay, annealed linearly from `start` to `end` over `total` units of
/// progress (here: episodes, so beta reaches 1 at the end of the run; Schaul et al. 2016 Sec. 3.4).
pub fn beta(start: f64, end: f64, progress: f64, total: f64) -> f64 {
    let frac = if total > 0.0 {
        (progress / total).clamp(0.0, 1.0)
    } else {
        1.0
    };
    start + frac * (end - start)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn epsilon_decays_per_episode_to_its_floor() {
        assert_eq!(epsilon(1.0, 0.99, 0.01, 0), 1.0);
        assert!((epsilon(1.0, 0.99, 0.01, 1) - 0.99).abs() < 1e-12);
        assert!((epsilon(1.0, 0.99, 0.01, 100) - 0.99f64.powi(100)).abs() < 1e-12);
        // 0.99^459 < 0.01 <= 0.99^458
        assert!(epsilon(1.0, 0.99, 0.01, 458) > 0.01);
        assert_eq!(epsilon(1.0, 0.99, 0.01, 459), 0.01);
        assert_eq!(epsilon(1.0, 0.99, 0.01, 10_000), 0.01);
    }

    #[test]
    fn beta_goes_linearly_from_start_to_end() {
        assert_eq!(beta(0.4, 1.0, 0.0, 500.0), 0.4);
        assert!((beta(0.4, 1.0, 250.0, 500.0) - 0.7).abs() < 1e-12);
        assert_eq!(beta(0.4, 1.0, 500.0, 500.0), 1.0);
        assert_eq!(beta(0.4, 1.0, 900.0, 500.0), 1.0);
    }
}
