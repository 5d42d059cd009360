//! What a checkpoint costs with a full replay buffer: every segment written (a run's first save,
//! and what every save cost before the rows were kept in segments) against a save after one
//! checkpoint interval of new transitions (what a save costs now).
//!
//! ```sh
//! cargo run --release -p trainer-host --example checkpoint_cost -- --json FILE
//! ```
//! Prints a Markdown table; `--json FILE` also writes the rows as JSON (`Row` below).

use std::path::PathBuf;
use std::time::Instant;

use clap::Parser;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use trainer_host::checkpoint::{
    self, CHECKPOINT_VERSION, CheckpointState, CheckpointTensors, RowsToSave, SEGMENT_ROWS,
};
use trainer_host::replay::{PerParams, Replay};

mod common;

/// Measures checkpoint saves over a filled replay buffer.
#[derive(Parser)]
struct Args {
    #[command(flatten)]
    buffer: common::FullBuffer,
    /// Transitions stored between two saves. Default 10,000 (25 episodes of about 400 steps, the
    /// generalist's `checkpoint_every`).
    #[arg(long, default_value_t = 10_000)]
    interval: usize,
    /// Saves measured of each kind. Default 3.
    #[arg(long, default_value_t = 3)]
    repeats: u32,
    /// Folder to write the checkpoints into. Default: a folder under the system's temporary one.
    #[arg(long)]
    dir: Option<PathBuf>,
    /// Also write the rows as JSON to this file. Default: none.
    #[arg(long)]
    json: Option<PathBuf>,
}

/// One kind of save, measured.
#[derive(serde::Serialize)]
struct Row {
    save: &'static str,
    rows_in_buffer: usize,
    state_len: usize,
    segments_written: usize,
    bytes_written: u64,
    seconds_median: f64,
}

fn main() -> anyhow::Result<()> {
    let a = Args::parse();
    let dir = a
        .dir
        .clone()
        .unwrap_or_else(|| std::env::temp_dir().join("checkpoint-cost"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir)?;
    let per = PerParams {
        alpha: 0.6,
        eps: 1e-6,
    };
    let mut replay = Replay::new(a.buffer.rows, a.buffer.state_len, Some(per));
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    push_random(&mut replay, &mut rng, a.buffer.state_len, a.buffer.rows);
    let saver = Saver {
        path: dir.join(checkpoint::CHECKPOINT_FILE),
        state: empty_state(),
    };
    let mut step = 1;
    let (full, segments) = every_segment(&a, &saver, &replay, &mut step)?;
    let incremental = after_interval(&a, &saver, &mut replay, &mut rng, segments, &mut step)?;
    let rows_out = vec![full, incremental];
    print_table(&rows_out, a.repeats);
    if let Some(p) = &a.json {
        std::fs::write(p, serde_json::to_string_pretty(&rows_out)? + "\n")?;
    }
    std::fs::remove_dir_all(&dir)?;
    Ok(())
}

/// Stores `n` transitions of random states, actions and rewards.
fn push_random(replay: &mut Replay, rng: &mut ChaCha8Rng, state_len: usize, n: usize) {
    let mut s = vec![0.0f32; state_len];
    for _ in 0..n {
        s.iter_mut().for_each(|x| *x = rng.random());
        replay.push(&s, &s, rng.random_range(0..5), rng.random(), 0.99);
    }
}

/// The state of a run that has not started; each save changes only its step count.
fn empty_state() -> CheckpointState {
    CheckpointState {
        version: CHECKPOINT_VERSION,
        algo: "per-d2mqn".into(),
        net: "dueling".into(),
        episodes_done: 0,
        total_steps: 0,
        updates: 0,
        rng_seed: "00".repeat(32),
        rng_stream: 0,
        rng_word_pos: "0".into(),
        replay_next: 0,
        replay_max_priority: 1.0,
        wall_s: 0.0,
        crc: Default::default(),
        replay_segments: Vec::new(),
        segment_rows: 0,
    }
}

/// The checkpoint file the saves write, and the state each of them writes.
struct Saver {
    path: PathBuf,
    state: CheckpointState,
}

impl Saver {
    /// One timed save of `replay` at `step`, writing the segments `written` says changed since
    /// the save that wrote `previous`: its seconds and the segments the checkpoint lists.
    fn save(
        &self,
        replay: &Replay,
        step: u64,
        written: &dyn Fn(std::ops::Range<usize>) -> bool,
        previous: &[checkpoint::SegmentRef],
    ) -> (
        f64,
        Result<Vec<checkpoint::SegmentRef>, checkpoint::CheckpointError>,
    ) {
        let mut st = self.state.clone();
        st.total_steps = step;
        let tensors = CheckpointTensors {
            replay_priorities: replay.state_without_rows().priorities,
            ..CheckpointTensors::default()
        };
        let rows = RowsToSave {
            rows: replay.rows(),
            row_len: replay.row_layout().len(),
            segment_rows: SEGMENT_ROWS,
            written,
        };
        let started = Instant::now();
        let segments = checkpoint::save(&self.path, &st, &tensors, &rows, previous);
        (started.elapsed().as_secs_f64(), segments)
    }
}

/// Bytes of one replay row on disk.
fn row_bytes(replay: &Replay) -> u64 {
    4 * replay.row_layout().len() as u64
}

/// Saves writing every segment, as every save was before; the row and the last save's segments.
fn every_segment(
    a: &Args,
    saver: &Saver,
    replay: &Replay,
    step: &mut u64,
) -> anyhow::Result<(Row, Vec<checkpoint::SegmentRef>)> {
    let mut full = Vec::new();
    let mut segments = Vec::new();
    for _ in 0..a.repeats {
        let (s, segs) = saver.save(replay, *step, &|_| true, &[]);
        *step += 1;
        full.push(s);
        segments = segs?;
    }
    let row = Row {
        save: "every segment (the first save; every save before)",
        rows_in_buffer: a.buffer.rows,
        state_len: a.buffer.state_len,
        segments_written: segments.len(),
        bytes_written: a.buffer.rows as u64 * row_bytes(replay),
        seconds_median: median(&mut full),
    };
    Ok((row, segments))
}

/// Saves after one interval of new transitions each, from the checkpoint that lists
/// `segments`: what a save costs now.
fn after_interval(
    a: &Args,
    saver: &Saver,
    replay: &mut Replay,
    rng: &mut ChaCha8Rng,
    mut segments: Vec<checkpoint::SegmentRef>,
    step: &mut u64,
) -> anyhow::Result<Row> {
    let mut incremental = Vec::new();
    let mut written = 0;
    for _ in 0..a.repeats {
        let mark = replay.mark();
        push_random(replay, rng, a.buffer.state_len, a.interval);
        let before: Vec<String> = segments.iter().map(|s| s.file.clone()).collect();
        let since = |r| replay.written_since(mark, r);
        let (s, segs) = saver.save(replay, *step, &since, &segments);
        *step += 1;
        incremental.push(s);
        segments = segs?;
        written = segments
            .iter()
            .filter(|s| !before.contains(&s.file))
            .count();
    }
    Ok(Row {
        save: "after one interval (what a save costs now)",
        rows_in_buffer: a.buffer.rows,
        state_len: a.buffer.state_len,
        segments_written: written,
        bytes_written: (written * SEGMENT_ROWS) as u64 * row_bytes(replay),
        seconds_median: median(&mut incremental),
    })
}

/// The rows as a Markdown table on stdout.
fn print_table(rows: &[Row], repeats: u32) {
    println!(
        "| save | rows | state values | segments written | MB written | s (median of {}) |",
        repeats
    );
    println!("|---|---|---|---|---|---|");
    for r in rows {
        println!(
            "| {} | {} | {} | {} | {:.0} | {:.3} |",
            r.save,
            r.rows_in_buffer,
            r.state_len,
            r.segments_written,
            r.bytes_written as f64 / 1e6,
            r.seconds_median
        );
    }
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}
