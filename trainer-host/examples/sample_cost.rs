//! What drawing a prioritized batch costs with a full replay buffer: `Replay::sample_into` (the
//! sum tree's descents, the importance weights, the rows gathered) and `update_priorities` (the
//! batch's new priorities), the `sample` and part of the `loss` laps of a training step
//! (docs/PERFORMANCE.md, "Where a training step goes").
//!
//! ```sh
//! cargo run --release -p trainer-host --example sample_cost -- --json FILE
//! ```
//! Prints a Markdown table; `--json FILE` also writes the rows as JSON (`Row` below).

use std::path::PathBuf;
use std::time::Instant;

use clap::Parser;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use trainer_host::replay::{Batch, PerParams, Replay};

mod common;

/// Measures batch draws from a filled prioritized buffer.
#[derive(Parser)]
struct Args {
    #[command(flatten)]
    buffer: common::FullBuffer,
    /// Transitions per batch. Default 64 (`batch_size`, paper Table 2).
    #[arg(long, default_value_t = 64)]
    batch: usize,
    /// Batches drawn per measurement. Default 20,000.
    #[arg(long, default_value_t = 20_000)]
    draws: u32,
    /// Measurements; the median is reported. Default 5.
    #[arg(long, default_value_t = 5)]
    repeats: u32,
    /// Also write the rows as JSON to this file. Default: none.
    #[arg(long)]
    json: Option<PathBuf>,
}

/// One part, measured.
#[derive(serde::Serialize)]
struct Row {
    part: &'static str,
    rows_in_buffer: usize,
    state_len: usize,
    batch: usize,
    us_per_batch_median: f64,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() -> anyhow::Result<()> {
    let a = Args::parse();
    let per = PerParams {
        alpha: 0.6,
        eps: 1e-6,
    };
    let mut replay = Replay::new(a.buffer.rows, a.buffer.state_len, Some(per));
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let state: Vec<f32> = (0..a.buffer.state_len).map(|i| i as f32 * 0.01).collect();
    for i in 0..a.buffer.rows {
        replay.push(&state, &state, i % 5, 1.0, 0.99);
    }
    // Priorities spread over three decades, as a trained buffer's are.
    let slots: Vec<usize> = (0..a.buffer.rows).collect();
    let td: Vec<f32> = (0..a.buffer.rows)
        .map(|_| 10f32.powf(rng.random_range(-2.0..1.0)))
        .collect();
    replay.update_priorities(&slots, &td);

    let mut batch = Batch::default();
    let new_td = vec![0.5f32; a.batch];
    let (mut sample_us, mut update_us) = (Vec::new(), Vec::new());
    for _ in 0..a.repeats {
        let started = Instant::now();
        for _ in 0..a.draws {
            replay.sample_into(a.batch, 0.4, &mut rng, &mut batch);
        }
        sample_us.push(started.elapsed().as_secs_f64() * 1e6 / f64::from(a.draws));
        let started = Instant::now();
        for _ in 0..a.draws {
            replay.sample_into(a.batch, 0.4, &mut rng, &mut batch);
            replay.update_priorities(&batch.slots, &new_td);
        }
        update_us.push(started.elapsed().as_secs_f64() * 1e6 / f64::from(a.draws));
    }
    let sample = median(sample_us);
    let both = median(update_us);
    let row = |part, us| Row {
        part,
        rows_in_buffer: a.buffer.rows,
        state_len: a.buffer.state_len,
        batch: a.batch,
        us_per_batch_median: us,
    };
    let rows = [
        row("sample_into", sample),
        row("update_priorities (after a draw)", both - sample),
    ];
    println!(
        "| part | rows | state values | batch | us per batch (median of {}) |",
        a.repeats
    );
    println!("|---|---|---|---|---|");
    for r in &rows {
        println!(
            "| {} | {} | {} | {} | {:.2} |",
            r.part, r.rows_in_buffer, r.state_len, r.batch, r.us_per_batch_median
        );
    }
    if let Some(path) = &a.json {
        std::fs::write(path, serde_json::to_string_pretty(&rows)? + "\n")?;
        println!("wrote {}", path.display());
    }
    Ok(())
}
