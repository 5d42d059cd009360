//! N independent environments stepped with one call, optionally across threads.
//!
//! The environments are split into `threads` contiguous chunks. Chunk 0 is stepped on the caller's
//! thread; each other chunk belongs to a worker thread that lives as long as the `VecEnv` (a thread
//! spawned per step costs more than stepping 32 environments). Each environment has its own
//! generator, so results do not depend on the number of threads: 1 thread and 4 give bit-identical
//! steps.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::mpsc::{Receiver, Sender, channel};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;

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

struct Worker {
    go: Option<Sender<()>>,
    handle: Option<JoinHandle<()>>,
}

/// N environments of one scenario.
pub struct VecEnv {
    chunks: Vec<Arc<Mutex<Chunk>>>,
    /// Workers for chunks 1.. (chunk 0 runs on the caller's thread).
    workers: Vec<Worker>,
    /// Each worker reports here when its chunk is done (`false` if a step panicked).
    done: Receiver<bool>,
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
        let (done_tx, done) = channel();
        let workers = chunks
            .iter()
            .skip(1)
            .map(|chunk| {
                let (go, go_rx) = channel::<()>();
                let chunk = Arc::clone(chunk);
                let done_tx = done_tx.clone();
                let handle = std::thread::spawn(move || {
                    while go_rx.recv().is_ok() {
                        let ok = catch_unwind(AssertUnwindSafe(|| lock(&chunk).run())).is_ok();
                        if done_tx.send(ok).is_err() {
                            break;
                        }
                    }
                });
                Worker {
                    go: Some(go),
                    handle: Some(handle),
                }
            })
            .collect();
        VecEnv {
            chunks,
            workers,
            done,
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
        assert_eq!(actions.len(), self.n, "one action per environment");
        for (k, chunk) in self.chunks.iter().enumerate() {
            let from = k * self.chunk_len;
            let mut c = lock(chunk);
            let len = c.envs.len();
            c.actions.copy_from_slice(&actions[from..from + len]);
        }
        for w in &self.workers {
            w.go.as_ref()
                .expect("worker alive")
                .send(())
                .expect("a VecEnv worker exited");
        }
        if let Some(first) = self.chunks.first() {
            lock(first).run();
        }
        for _ in &self.workers {
            let ok = self.done.recv().expect("a VecEnv worker exited");
            assert!(ok, "an environment step panicked in a VecEnv worker");
        }
        let mut out = Vec::with_capacity(self.n);
        for chunk in &self.chunks {
            out.append(&mut lock(chunk).out);
        }
        out
    }
}

impl Drop for VecEnv {
    fn drop(&mut self) {
        for w in &mut self.workers {
            w.go.take(); // closing the channel ends the worker's loop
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
