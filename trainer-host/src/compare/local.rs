//! The local executor: the runs on this machine, `jobs` worker threads at a time, each run
//! through [`run_one`] on one libtorch thread.
//!
//! An executor is a function of this shape: it brings every run of `specs` to finished (or
//! failed) with [`run_one`] and feeds each outcome to [`Progress::record`]; `compare` calls it
//! once for the matrix and once for the transfer runs, which start from the matrix's. Another
//! executor (a cluster's batch queue) is one more module beside this one.

use std::collections::VecDeque;
use std::sync::{Mutex, mpsc};
use std::time::Instant;

use super::args::CompareArgs;
use super::job::{Progress, run_one};
use super::runs::{RunSpec, finished_result};
use crate::checkpoint::CHECKPOINT_FILE;

/// Runs `specs` on `jobs` worker threads, reporting each finished run to `progress`.
pub fn run_pool(args: &CompareArgs, specs: &[RunSpec], jobs: usize, progress: &mut Progress) {
    let queue = Mutex::new(specs.iter().cloned().collect::<VecDeque<_>>());
    let (tx, rx) = mpsc::channel();
    std::thread::scope(|scope| {
        for _ in 0..jobs.min(specs.len()).max(1) {
            let tx = tx.clone();
            let queue = &queue;
            scope.spawn(move || {
                loop {
                    let Some(spec) = queue.lock().expect("queue lock").pop_front() else {
                        break;
                    };
                    let t = Instant::now();
                    let result = run_one(args, &spec);
                    if tx.send((spec, result, t.elapsed().as_secs_f64())).is_err() {
                        break;
                    }
                }
            });
        }
        drop(tx);
        for (spec, result, wall) in rx {
            progress.record(&spec, result, wall);
        }
    });
}

/// `--dry-run`: the runs this call would train, and how each would start.
pub fn dry_run(args: &CompareArgs, matrix: &[RunSpec], transfer: &[RunSpec]) {
    for spec in matrix.iter().chain(transfer) {
        let what = if finished_result(&spec.dir, args.base.episodes).is_some() {
            "finished, skipped"
        } else if spec.dir.join(CHECKPOINT_FILE).exists() {
            "resume from its checkpoint"
        } else {
            "train from the start"
        };
        println!("[compare] dry run: {}: {what}", spec.label());
    }
}
