//! Learning curves in the style of the paper's Figs. 8-12: per-episode reward as points and its
//! moving average as a line, one colour per run, with a legend.

use std::path::{Path, PathBuf};

use plotters::prelude::*;

use crate::run::{RunError, read_metrics};

/// A plot that could not be drawn.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PlotError {
    /// A run's `metrics.csv` could not be read.
    #[error(transparent)]
    Run(#[from] RunError),
    /// The PNG could not be drawn or written.
    #[error("{path}: plotting failed: {reason}")]
    Draw {
        /// The PNG.
        path: String,
        /// What failed.
        reason: String,
    },
}

/// One run's episode rewards.
#[derive(Clone, Debug)]
pub struct Curve {
    /// Legend label (the run directory's name).
    pub label: String,
    /// Reward of each episode, in order.
    pub rewards: Vec<f64>,
}

/// Reads `RUN/metrics.csv`'s episode rewards ([`crate::run::read_metrics`]).
pub fn read_curve(run: &Path) -> Result<Curve, RunError> {
    let rewards = read_metrics(run)?.iter().map(|m| m.reward).collect();
    let label = run
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| run.display().to_string());
    Ok(Curve { label, rewards })
}

/// Trailing moving average over `window` episodes (shorter at the start).
pub fn moving_average(values: &[f64], window: usize) -> Vec<f64> {
    let window = window.max(1);
    let mut out = Vec::with_capacity(values.len());
    let mut sum = 0.0;
    for (i, v) in values.iter().enumerate() {
        sum += v;
        if i >= window {
            sum -= values[i - window];
        }
        out.push(sum / (i + 1).min(window) as f64);
    }
    out
}

/// Draws the curves of `runs` into the PNG `out`.
pub fn plot(runs: &[PathBuf], out: &Path, window: usize) -> Result<(), PlotError> {
    let curves = runs
        .iter()
        .map(|r| read_curve(r))
        .collect::<Result<Vec<_>, _>>()?;
    draw(&curves, out, window).map_err(|e| PlotError::Draw {
        path: out.display().to_string(),
        reason: e.to_string(),
    })
}

/// How a reward chart looks: the `plot` command's and `compare`'s figures differ only in these.
#[derive(Clone, Copy, Debug)]
pub struct ChartStyle<'a> {
    /// Caption above the chart.
    pub title: &'a str,
    /// Font size of the caption.
    pub title_size: u32,
    /// Label of the y axis.
    pub y_desc: &'a str,
    /// Radius of the per-episode points (pixels).
    pub point_radius: i32,
    /// Opacity of the per-episode points (0 to 1).
    pub point_alpha: f64,
}

/// The `plot` command's style.
pub const PLOT_STYLE: ChartStyle<'static> = ChartStyle {
    title: "Episode reward",
    title_size: 28,
    y_desc: "episode reward",
    point_radius: 3,
    point_alpha: 0.35,
};

fn draw(curves: &[Curve], out: &Path, window: usize) -> Result<(), Box<dyn std::error::Error>> {
    draw_curves(curves, out, window, &PLOT_STYLE)
}

/// Draws each curve's values as points and their `window`-episode moving average as a line, one
/// colour per curve, with a legend, into the PNG `out`.
pub fn draw_curves(
    curves: &[Curve],
    out: &Path,
    window: usize,
    style: &ChartStyle,
) -> Result<(), Box<dyn std::error::Error>> {
    let n = curves
        .iter()
        .map(|c| c.rewards.len())
        .max()
        .unwrap_or(0)
        .max(1);
    let (mut lo, mut hi) = curves
        .iter()
        .flat_map(|c| c.rewards.iter().copied())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if !lo.is_finite() {
        (lo, hi) = (0.0, 1.0);
    }
    let pad = ((hi - lo) * 0.05).max(1.0);
    let root = BitMapBackend::new(out, (1200, 700)).into_drawing_area();
    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(style.title, ("sans-serif", style.title_size))
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(80)
        .build_cartesian_2d(0f64..n as f64, (lo - pad)..(hi + pad))?;
    chart
        .configure_mesh()
        .x_desc("episode")
        .y_desc(style.y_desc)
        .label_style(("sans-serif", 16))
        .axis_desc_style(("sans-serif", 18))
        .draw()?;
    for (i, curve) in curves.iter().enumerate() {
        let colour = Palette99::pick(i).to_rgba();
        chart.draw_series(curve.rewards.iter().enumerate().map(|(e, &r)| {
            Circle::new(
                (e as f64, r),
                style.point_radius,
                colour.mix(style.point_alpha).filled(),
            )
        }))?;
        let avg = moving_average(&curve.rewards, window);
        chart
            .draw_series(LineSeries::new(
                avg.iter().enumerate().map(|(e, &r)| (e as f64, r)),
                colour.stroke_width(3),
            ))?
            .label(format!("{} ({window}-episode mean)", curve.label))
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 25, y)], colour.stroke_width(3))
            });
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperLeft)
        .label_font(("sans-serif", 16))
        .draw()?;
    root.present()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn moving_average_is_trailing() {
        let avg = moving_average(&[1.0, 3.0, 5.0, 7.0], 2);
        assert_eq!(avg, vec![1.0, 2.0, 4.0, 6.0]);
    }
}
