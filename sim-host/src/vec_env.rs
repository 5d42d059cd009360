//! N independent environments stepped with one call, optionally across threads.
//!
//! The environments are split into `threads` contiguous chunks. Chunk 0 is stepped on the caller's
//! thread; each other chunk belongs to a worker thread that lives as long as the `VecEnv` (a thread
//! spawned per step costs more than stepping 32 environments). Each environment has its own
//! generator, so results do not depend on the number of threads: 1 thread and 4 give bit-identical
//! steps.
//!
//! A step of 8 environments takes about 20 us, and waking a sleeping thread takes tens of
//! microseconds in a VM, so caller and workers hand over through [`Signal`]: a counter each side
//! spins on for up to [`SPIN`] before it sleeps on a condition variable.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use crate::env::{Env, EnvParams, Observation, Step};
use crate::scenario::Scenario;

/// The environments of one thread, with the actions to apply and the steps they gave.
struct Chunk {
    envs: Vec<Env>,
    actions: Vec<usize>,
    out: Vec<Step>,
}

impl Chunk {
    fn run(&mut self) {
        let Chunk { envs, actions, out } = self;
        out.clear();
        out.extend(envs.iter_mut().zip(actions.iter()).map(|(e, &a)| e.step(a)));
    }
}

/// How long a side of a [`Signal`] busy-waits before it yields: the other side usually answers
/// within microseconds.
const SPIN_HOT: Duration = Duration::from_micros(10);
/// How long a side of a [`Signal`] keeps checking (yielding its core between checks, so that a
/// loaded machine runs the thread being waited for) before it sleeps: longer than the Python side
/// of a vector step, so a worker is awake for the next one; short enough that an idle `VecEnv`
/// costs no CPU.
const SPIN: Duration = Duration::from_micros(200);

/// One worker's handshake with the caller. The caller bumps `started` to hand over a step; the
/// worker sets `finished` to the same value when its chunk is done. The counters and `sleepers`
/// are `SeqCst`: a side that stores a counter and then finds no sleeper can skip the wake-up
/// system call, because a sleeper registers before its last check.
#[derive(Default)]
struct Signal {
    started: AtomicU64,
    finished: AtomicU64,
    /// A step panicked in the worker.
    panicked: AtomicBool,
    /// The `VecEnv` is dropped: the worker ends.
    stop: AtomicBool,
    /// Threads asleep (or about to sleep) on `wake`.
    sleepers: AtomicUsize,
    sleep: Mutex<()>,
    wake: Condvar,
}

impl Signal {
    /// Wakes whoever sleeps on this signal (call after storing what it waits for).
    fn notify(&self) {
        if self.sleepers.load(Ordering::SeqCst) > 0 {
            // Taking the lock orders this after the sleeper's last check: no wake-up is lost.
            drop(self.sleep.lock().unwrap_or_else(|e| e.into_inner()));
            self.wake.notify_all();
        }
    }

    /// Returns once `ready` holds: busy-waiting for [`SPIN_HOT`], yielding until [`SPIN`], then
    /// sleeping until notified.
    fn wait(&self, ready: impl Fn() -> bool) {
        let start = Instant::now();
        while start.elapsed() < SPIN_HOT {
            for _ in 0..32 {
                if ready() {
                    return;
                }
                std::hint::spin_loop();
            }
        }
        while start.elapsed() < SPIN {
            if ready() {
                return;
            }
            std::thread::yield_now();
        }
        let mut guard = self.sleep.lock().unwrap_or_else(|e| e.into_inner());
        self.sleepers.fetch_add(1, Ordering::SeqCst);
        while !ready() {
            // The timeout only bounds the cost of a bug; `notify` is what wakes.
            guard = self
                .wake
                .wait_timeout(guard, Duration::from_millis(50))
                .unwrap_or_else(|e| e.into_inner())
                .0;
        }
        self.sleepers.fetch_sub(1, Ordering::SeqCst);
    }
}

struct Worker {
    signal: Arc<Signal>,
    handle: Option<JoinHandle<()>>,
}

/// N environments of one scenario.
pub struct VecEnv {
    chunks: Vec<Arc<Mutex<Chunk>>>,
    /// Workers for chunks 1.. (chunk 0 runs on the caller's thread).
    workers: Vec<Worker>,
    /// Steps handed to the workers so far (the value of their signals' `started`).
    generation: u64,
    /// Environment i is `chunks[i / chunk_len].envs[i % chunk_len]`.
    chunk_len: usize,
    n: usize,
}

fn lock(c: &Mutex<Chunk>) -> MutexGuard<'_, Chunk> {
    c.lock().expect("a VecEnv worker panicked while stepping")
}

impl VecEnv {
    /// `n` environments of `scenario`, stepped on up to `threads` threads (`0` or `1`: only the
    /// caller's thread). Environment i is reset with seed i until [`VecEnv::reset`] is called.
    pub fn new(scenario: Scenario, params: EnvParams, n: usize, threads: usize) -> VecEnv {
        let threads = threads.clamp(1, n.max(1));
        let chunk_len = n.div_ceil(threads).max(1);
        let mut envs: Vec<Env> = (0..n)
            .map(|i| {
                let mut e = Env::new(scenario.clone(), params.clone());
                e.reset(i as u64);
                e
            })
            .collect();
        let mut chunks = Vec::new();
        while !envs.is_empty() {
            let rest = envs.split_off(chunk_len.min(envs.len()));
            chunks.push(Arc::new(Mutex::new(Chunk {
                actions: vec![0; envs.len()],
                out: Vec::with_capacity(envs.len()),
                envs,
            })));
            envs = rest;
        }
        let workers = chunks
            .iter()
            .skip(1)
            .map(|chunk| {
                let signal = Arc::new(Signal::default());
                let (chunk, sig) = (Arc::clone(chunk), Arc::clone(&signal));
                let handle = std::thread::spawn(move || {
                    let mut seen = 0;
                    loop {
                        sig.wait(|| {
                            sig.started.load(Ordering::SeqCst) != seen
                                || sig.stop.load(Ordering::SeqCst)
                        });
                        if sig.stop.load(Ordering::Acquire) {
                            break;
                        }
                        seen = sig.started.load(Ordering::SeqCst);
                        if catch_unwind(AssertUnwindSafe(|| lock(&chunk).run())).is_err() {
                            sig.panicked.store(true, Ordering::Release);
                        }
                        sig.finished.store(seen, Ordering::SeqCst);
                        sig.notify();
                    }
                });
                Worker {
                    signal,
                    handle: Some(handle),
                }
            })
            .collect();
        VecEnv {
            chunks,
            workers,
            generation: 0,
            chunk_len,
            n,
        }
    }

    /// Number of environments.
    pub fn len(&self) -> usize {
        self.n
    }

    /// True when there are no environments.
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// Threads used by [`VecEnv::step`] (the caller's included).
    pub fn threads(&self) -> usize {
        self.chunks.len().max(1)
    }

    /// Resets every environment, environment i with `seeds[i]`.
    ///
    /// # Panics
    /// If `seeds.len() != self.len()`.
    pub fn reset(&mut self, seeds: &[u64]) -> Vec<Observation> {
        assert_eq!(seeds.len(), self.n, "one seed per environment");
        (0..self.n).map(|i| self.reset_one(i, seeds[i])).collect()
    }

    /// Resets environment `i` alone (after its episode ended), with `seed`.
    ///
    /// # Panics
    /// If `i >= self.len()`.
    pub fn reset_one(&mut self, i: usize, seed: u64) -> Observation {
        self.with_env(i, |e| e.reset(seed))
    }

    /// Runs `f` on environment `i` (to read its world, set a pose, ...).
    ///
    /// # Panics
    /// If `i >= self.len()`.
    pub fn with_env<R>(&mut self, i: usize, f: impl FnOnce(&mut Env) -> R) -> R {
        assert!(i < self.n, "environment {i} of {}", self.n);
        let mut c = lock(&self.chunks[i / self.chunk_len]);
        f(&mut c.envs[i % self.chunk_len])
    }

    /// Steps every environment, environment i with `actions[i]`; results in environment order.
    ///
    /// # Panics
    /// If `actions.len() != self.len()`.
    pub fn step(&mut self, actions: &[usize]) -> Vec<Step> {
        self.start_step(actions).finish()
    }

    /// Hands the workers their chunks of a step and returns at once; [`PendingStep::finish`] steps
    /// the caller's chunk, waits for the workers and gives the results. What the caller does in
    /// between overlaps the workers (the Python module allocates its output arrays there).
    ///
    /// # Panics
    /// If `actions.len() != self.len()`.
    pub fn start_step(&mut self, actions: &[usize]) -> PendingStep<'_> {
        assert_eq!(actions.len(), self.n, "one action per environment");
        for (k, chunk) in self.chunks.iter().enumerate() {
            let from = k * self.chunk_len;
            let mut c = lock(chunk);
            let len = c.envs.len();
            c.actions.copy_from_slice(&actions[from..from + len]);
        }
        self.generation += 1;
        for w in &self.workers {
            w.signal.started.store(self.generation, Ordering::SeqCst);
            w.signal.notify();
        }
        PendingStep {
            envs: self,
            finished: false,
        }
    }

    fn finish_step(&mut self) -> Vec<Step> {
        if let Some(first) = self.chunks.first() {
            lock(first).run();
        }
        for w in &self.workers {
            let s = &w.signal;
            s.wait(|| s.finished.load(Ordering::SeqCst) == self.generation);
            assert!(
                !s.panicked.load(Ordering::Acquire),
                "an environment step panicked in a VecEnv worker"
            );
        }
        let mut out = Vec::with_capacity(self.n);
        for chunk in &self.chunks {
            out.append(&mut lock(chunk).out);
        }
        out
    }
}

/// A step whose worker chunks run ([`VecEnv::start_step`]). Dropped without
/// [`finish`](PendingStep::finish), it finishes the step and drops the results, so the workers
/// and the caller's chunk never part ways.
#[must_use = "finish() gives the step's results"]
pub struct PendingStep<'a> {
    envs: &'a mut VecEnv,
    finished: bool,
}

impl PendingStep<'_> {
    /// Steps the caller's chunk, waits for the workers; results in environment order.
    pub fn finish(mut self) -> Vec<Step> {
        self.finished = true;
        self.envs.finish_step()
    }
}

impl Drop for PendingStep<'_> {
    fn drop(&mut self) {
        if !self.finished {
            self.envs.finish_step();
        }
    }
}

impl Drop for VecEnv {
    fn drop(&mut self) {
        for w in &self.workers {
            w.signal.stop.store(true, Ordering::SeqCst);
            w.signal.notify();
        }
        for w in &mut self.workers {
            if let Some(h) = w.handle.take() {
                let _ = h.join();
            }
        }
    }
}

impl std::fmt::Debug for VecEnv {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("VecEnv")
            .field("n", &self.n)
            .field("threads", &self.threads())
            .finish()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn states(steps: &[Step]) -> Vec<[f32; policy_core::STATE_LEN]> {
        steps.iter().map(|s| s.obs.state).collect()
    }

    #[test]
    fn a_pending_step_dropped_unfinished_still_steps_every_environment() {
        let scenario = Scenario::builtin("dynamic").unwrap();
        let mut dropped = VecEnv::new(scenario.clone(), EnvParams::default(), 5, 2);
        let mut finished = VecEnv::new(scenario, EnvParams::default(), 5, 2);
        let actions = [0, 1, 2, 3, 4];
        drop(dropped.start_step(&actions));
        let first = finished.start_step(&actions).finish();
        assert_eq!(first.len(), 5);
        for _ in 0..50 {
            assert_eq!(
                states(&dropped.step(&actions)),
                states(&finished.step(&actions))
            );
        }
    }
}
