//! Simulator scaling (docs/PERFORMANCE.md, "Simulator scaling (Rapier)"): world and env steps/s
//! with 4, 16, 64, 100, 144 and 256 generated obstacles for both LIDAR casters, and the cost of one scan by
//! shape count, which sets `world::AUTO_BRUTE_FORCE_MAX_SHAPES`.
//!
//! `cargo bench -p sim-host --bench scaling [-- STEPS]`: STEPS world steps (and env steps) per
//! cell, default 100,000; scans per cell STEPS / 5. One thread. Every cell is the fastest of 5
//! runs, timed in the thread's CPU time (`bench::Timing`; wall-clock where Linux's schedstat is
//! missing): the machine is shared, and other processes only ever slow a run down.

use sim_host::bench::{bench_env, bench_scan, bench_world, generated_scenario, timed};
use sim_host::world::{RayCaster, World};
use sim_host::{EnvParams, Scenario};

/// Runs per cell; the fastest one is reported.
const RUNS: usize = 5;

/// The shortest of [`RUNS`] runs of `f` (seconds).
fn fastest(mut f: impl FnMut() -> f64) -> f64 {
    (0..RUNS).map(|_| f()).fold(f64::INFINITY, f64::min)
}

fn caster_name(c: RayCaster) -> &'static str {
    match c {
        RayCaster::Auto => "auto",
        RayCaster::BruteForce => "brute force",
        RayCaster::QueryPipeline => "query pipeline",
    }
}

fn main() {
    let steps = std::env::args()
        .skip(1)
        .find_map(|a| a.parse::<u64>().ok())
        .unwrap_or(100_000);
    let scans = (steps / 5).max(1);
    let params = EnvParams::default();
    let shapes = |s: &Scenario| s.walls.len() + s.obstacles.len();

    println!(
        "## The paper's scenarios ({steps} env steps a cell, fastest of {RUNS}, thread CPU time, \
         one thread)\n\n`Env::step` with random actions (resets included), default `EnvParams`: \
         the figure of `sim-host bench` without the other processes' share of the core.\n"
    );
    println!("| scenario | shapes | env steps/s | caster (Auto) |");
    println!("|---|---:|---:|---|");
    // Env steps/s of `Env::step` in `sc` with the default caster, and the caster `Auto` picks.
    let env_rate = |sc: &Scenario| {
        let rate = steps as f64
            / fastest(|| {
                timed(|| {
                    bench_env(sc, &params, steps);
                })
                .seconds()
            });
        (rate, World::new(sc, params.robot_radius).ray_caster())
    };
    for name in ["static", "dynamic", "complex"] {
        let sc = Scenario::builtin(name).expect("builtin scenario");
        let (env, auto) = env_rate(&sc);
        println!(
            "| {name} | {} | {env:.0} | {} |",
            shapes(&sc),
            caster_name(auto)
        );
    }

    println!(
        "\n## Steps/s by obstacle count ({steps} steps a cell, fastest of {RUNS}, thread CPU time, one thread)\n\n\
         World step: obstacles advance 0.2 s, the robot's body moves, one 24-ray scan (robot at \
         random poses). Env step: `Env::step` with random actions (resets included), default \
         caster (`Auto`).\n"
    );
    println!(
        "| obstacles | shapes | world, brute force | world, query pipeline | env, Auto (caster) |"
    );
    println!("|---:|---:|---:|---:|---|");
    for n in [4, 16, 64, 100, 144, 256] {
        let sc = generated_scenario(n);
        let world = |c| steps as f64 / fastest(|| bench_world(&sc, &params, c, steps).seconds());
        let brute = world(RayCaster::BruteForce);
        let query = world(RayCaster::QueryPipeline);
        let (env, auto) = env_rate(&sc);
        println!(
            "| {n} | {} | {brute:.0} | {query:.0} | {env:.0} ({}) |",
            shapes(&sc),
            caster_name(auto)
        );
    }

    println!(
        "\n## One 24-ray scan by shape count ({scans} scans a cell at random poses, nothing \
         moving, fastest of {RUNS}, thread CPU time)\n"
    );
    println!("| world | shapes | brute force (ns) | query pipeline (ns) | faster |");
    println!("|---|---:|---:|---:|---|");
    let mut worlds: Vec<Scenario> = ["static", "dynamic", "complex"]
        .iter()
        .map(|name| Scenario::builtin(name).expect("builtin scenario"))
        .collect();
    worlds.extend(
        [0, 4, 8, 16, 32, 48, 64, 80, 96, 112, 128, 160, 196, 256]
            .into_iter()
            .map(generated_scenario),
    );
    for sc in &worlds {
        let scan = |c| fastest(|| bench_scan(sc, &params, c, scans).seconds()) * 1e9 / scans as f64;
        let brute = scan(RayCaster::BruteForce);
        let query = scan(RayCaster::QueryPipeline);
        let faster = if brute <= query {
            RayCaster::BruteForce
        } else {
            RayCaster::QueryPipeline
        };
        println!(
            "| {} | {} | {brute:.0} | {query:.0} | {} |",
            sc.name(),
            shapes(sc),
            caster_name(faster)
        );
    }
}
