//! The report's figures, PNGs in the style of the paper's Figs. 8-12: each algorithm's runs in a
//! scenario ([`crate::plot::plot`]), the algorithms' seed-mean curves overlaid (Fig. 11), and a
//! transfer run against the same algorithm from scratch (Fig. 12).

use std::path::Path;

use super::args::{CompareArgs, CompareError, file_err, run_err};
use super::runs::FinishedRun;
use super::stats::mean_curve;
use crate::config::Algo;
use crate::plot::{ChartStyle, Curve, draw_curves};

/// The seed-mean episode reward of `runs` (as long as the shortest run).
pub fn seed_mean(runs: &[&FinishedRun]) -> Vec<f64> {
    mean_curve(&runs.iter().map(|r| r.rewards()).collect::<Vec<_>>())
}

/// Draws scenario `stem`'s figures from its finished `runs`: `fig-reward-STEM-ALGO.png` per
/// algorithm with runs, then `fig-overlay-STEM.png`; returns their file names.
pub fn scenario_figures(
    args: &CompareArgs,
    stem: &str,
    runs: &[&FinishedRun],
) -> Result<Vec<String>, CompareError> {
    let mut figures = Vec::new();
    let of = |algo: Algo| -> Vec<&FinishedRun> {
        runs.iter()
            .copied()
            .filter(|r| r.spec.algo == algo)
            .collect()
    };
    for &algo in &args.algos {
        let dirs: Vec<_> = of(algo).iter().map(|r| r.spec.dir.clone()).collect();
        if dirs.is_empty() {
            continue;
        }
        let name = format!("fig-reward-{stem}-{algo}.png");
        crate::plot::plot(&dirs, &args.out.join(&name), args.window)
            .map_err(run_err(Path::new(&name)))?;
        figures.push(name);
    }
    let lines: Vec<Curve> = args
        .algos
        .iter()
        .filter_map(|&algo| {
            let mine = of(algo);
            (!mine.is_empty()).then(|| Curve {
                label: format!("{algo}, mean of {} seed(s)", mine.len()),
                rewards: seed_mean(&mine),
            })
        })
        .collect();
    if !lines.is_empty() {
        let name = format!("fig-overlay-{stem}.png");
        draw_lines(
            &args.out.join(&name),
            &format!("Scenario {stem}: episode reward, the algorithms overlaid (Fig. 11)"),
            &lines,
            args.window,
        )?;
        figures.push(name);
    }
    Ok(figures)
}

/// Draws `fig-transfer-FROM-to-STEM-ALGO.png`: the seed-mean curve of the transfer runs and,
/// when there are any, of the same seeds from scratch; returns its file name.
pub fn transfer_figure(
    args: &CompareArgs,
    from: &str,
    stem: &str,
    algo: Algo,
    transfer: &[f64],
    scratch: Option<&[f64]>,
) -> Result<String, CompareError> {
    let mut lines = vec![Curve {
        label: format!("{algo} in {stem}, from {from}"),
        rewards: transfer.to_vec(),
    }];
    if let Some(scratch) = scratch {
        lines.push(Curve {
            label: format!("{algo} in {stem}, from scratch"),
            rewards: scratch.to_vec(),
        });
    }
    let name = format!("fig-transfer-{from}-to-{stem}-{algo}.png");
    draw_lines(
        &args.out.join(&name),
        &format!("{algo}: {from} -> {stem} vs {stem} from scratch (Fig. 12)"),
        &lines,
        args.window,
    )?;
    Ok(name)
}

/// Moving averages of `lines` (raw values as faint points), one colour each, with a legend.
fn draw_lines(out: &Path, title: &str, lines: &[Curve], window: usize) -> Result<(), CompareError> {
    let style = ChartStyle {
        title,
        title_size: 26,
        y_desc: "episode reward (sum over the episode)",
        point_radius: 2,
        point_alpha: 0.2,
    };
    draw_curves(lines, out, window, &style)
        .map_err(|e| file_err(out, format!("plotting failed: {e}")))
}
