//! The paper's figures (docs/SPEC.md section 7), the one place they are written: Tables 3-5
//! ([`PAPER`]), PER-D2MQN's reward after convergence ([`PAPER_REWARD`]), the transfer result
//! ([`PAPER_TRANSFER`]), and our targets for the greedy int8 policies (docs/SPEC.md section 20)
//! ([`TARGETS`]).

use crate::config::Algo;

/// One cell of the paper's Tables 3, 4 and 5 (docs/SPEC.md section 7): success rate over the 500
/// training episodes (%), mean steps and mean seconds per goal reached (None: the paper gives
/// "-").
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PaperRow {
    /// Scenario name (`static` = (a), `dynamic` = (b), `complex` = (c)).
    pub scenario: &'static str,
    /// Algorithm.
    pub algo: Algo,
    /// Success rate, percent.
    pub success_pct: f64,
    /// Mean steps per goal.
    pub steps: Option<f64>,
    /// Mean seconds per goal.
    pub seconds: Option<f64>,
}

const fn row(
    scenario: &'static str,
    algo: Algo,
    success_pct: f64,
    steps: Option<f64>,
    seconds: Option<f64>,
) -> PaperRow {
    PaperRow {
        scenario,
        algo,
        success_pct,
        steps,
        seconds,
    }
}

/// The paper's Tables 3 (a), 4 (b) and 5 (c), as docs/SPEC.md section 7 copies them.
pub const PAPER: [PaperRow; 12] = [
    row("static", Algo::Dqn, 13.6, Some(161.0), Some(78.0)),
    row("static", Algo::DuelDqn, 36.2, Some(94.0), Some(45.0)),
    row("static", Algo::PmrDqn, 57.6, Some(74.0), Some(38.0)),
    row("static", Algo::PerD2mqn, 65.8, Some(64.0), Some(31.0)),
    row("dynamic", Algo::Dqn, 9.5, Some(357.0), Some(174.0)),
    row("dynamic", Algo::DuelDqn, 27.7, Some(144.0), Some(70.0)),
    row("dynamic", Algo::PmrDqn, 46.3, Some(88.0), Some(43.0)),
    row("dynamic", Algo::PerD2mqn, 52.7, Some(77.0), Some(38.0)),
    row("complex", Algo::Dqn, 0.2, None, None),
    row("complex", Algo::DuelDqn, 12.2, Some(238.0), Some(116.0)),
    row("complex", Algo::PmrDqn, 23.8, Some(167.0), Some(81.0)),
    row("complex", Algo::PerD2mqn, 44.6, Some(91.0), Some(44.0)),
];

/// The paper's average episode reward of PER-D2MQN after convergence (docs/SPEC.md section 7).
pub const PAPER_REWARD: [(&str, &str); 3] = [
    ("static", "~7500"),
    ("dynamic", "~6200"),
    ("complex", "4800-6000"),
];

/// The paper's transfer result (a) -> (b) (docs/SPEC.md section 7, Fig. 12).
pub const PAPER_TRANSFER: &str = "episode reward converges to ~8000 after ~130 episodes with \
transfer, unstable between 4000 and 8000 without";

/// Our targets (docs/SPEC.md section 20) for PER-D2MQN's greedy final policy through policy-core
/// int8: share of collision-free evaluation episodes (%), per scenario; int8 within this many
/// points of f32.
pub const TARGETS: [(&str, f64); 3] = [("static", 90.0), ("dynamic", 85.0), ("complex", 75.0)];
/// Target (docs/SPEC.md section 20): int8 success within this many percentage points of f32.
pub const TARGET_INT8_GAP: f64 = 2.0;

/// The paper's label of a scenario.
pub fn paper_label(stem: &str) -> &'static str {
    match stem {
        "static" => "(a) static, Table 3, Fig. 8",
        "dynamic" => "(b) dynamic, Table 4, Fig. 9",
        "complex" => "(c) complex, Table 5, Fig. 10",
        _ => "not in the paper",
    }
}

/// The paper's row for a scenario and algorithm.
pub fn paper_row(stem: &str, algo: Algo) -> Option<&'static PaperRow> {
    PAPER.iter().find(|r| r.scenario == stem && r.algo == algo)
}

/// Simulated seconds per step that the paper's Tables 3-5 imply: the mean of its seconds over
/// its steps per goal.
pub fn paper_seconds_per_step() -> f64 {
    let ratios: Vec<f64> = PAPER
        .iter()
        .filter_map(|r| Some(r.seconds? / r.steps?))
        .collect();
    ratios.iter().sum::<f64>() / ratios.len() as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_table_is_complete() {
        for stem in ["static", "dynamic", "complex"] {
            for algo in [Algo::Dqn, Algo::DuelDqn, Algo::PmrDqn, Algo::PerD2mqn] {
                assert!(paper_row(stem, algo).is_some(), "{stem} {algo}");
            }
        }
        assert_eq!(
            paper_row("static", Algo::PerD2mqn).unwrap().success_pct,
            65.8
        );
    }
}
