//! int8 vs f32 action agreement of exported models on held-out states (docs/PERFORMANCE.md).
//!
//! ```text
//! cargo run --release -p trainer-host --example quant_agreement -- \
//!     runs/default/policy.safetensors [MODEL.postcard ...]
//! ```
//!
//! The eval states are those the f32 network visits in greedy rollouts: 20 episodes from raw
//! seeds 5000 and 9000 in scenario static and 20 from seed 5000 in dynamic and complex (the
//! export's calibration rollouts use `CALIBRATION_SEED`, apart from these). Each model file given
//! is scored on them; without one, the network is quantised here by the current writer with its
//! default weight widths and two alternatives (int8 everywhere, 12-bit everywhere), calibrated on
//! 20 greedy static episodes from seed 1000, and those models are scored (with the writer's time
//! and the file size).

use std::convert::Infallible;
use std::path::Path;

use policy_core::quant::WeightWidth;
use policy_core::writer::{ModelMeta, QuantConfig, encode, quantise_with};
use policy_core::{ActionTable, FloatNetwork, Model, Normalisation, STATE_LEN};
use sim_host::rollout::{Command, Event, run_episode};
use trainer_host::export::read_float_safetensors;

/// Raw states of greedy f32 rollouts, `episodes` episodes from raw seed `first_seed`.
fn rollout_states(
    net: &FloatNetwork,
    norm: &Normalisation,
    scenario: &str,
    episodes: u64,
    first_seed: u64,
) -> Vec<[f32; STATE_LEN]> {
    let scenario = sim_host::load_scenario(scenario).expect("built-in scenario");
    let mut env = sim_host::Env::new(scenario, sim_host::EnvParams::default());
    let mut states = Vec::new();
    for episode in 0..episodes {
        let greedy = |obs: &sim_host::Observation| {
            Ok::<_, Infallible>(Command::Action(net.infer(norm, &obs.state).action))
        };
        let record = |event: Event<'_>| {
            states.extend(event.next_observation().map(|o| o.state));
            Ok(())
        };
        let seed = first_seed + episode;
        let Ok(_) = run_episode(&mut env, episode as u32, seed, greedy, record);
    }
    states
}

/// Share of `states` on which `model` picks the f32 network's action.
fn agreement(
    net: &FloatNetwork,
    norm: &Normalisation,
    model: &Model<'_>,
    states: &[[f32; STATE_LEN]],
) -> f64 {
    let same = states
        .iter()
        .filter(|s| model.infer(*s).unwrap().action == net.infer(norm, s).action)
        .count();
    same as f64 / states.len().max(1) as f64
}

fn main() {
    let mut args = std::env::args().skip(1);
    let Some(weights) = args.next() else {
        eprintln!("usage: quant_agreement FLOAT.safetensors [MODEL.postcard ...]");
        std::process::exit(2);
    };
    let (net, norm) = read_float_safetensors(Path::new(&weights)).unwrap_or_else(|e| {
        eprintln!("{e}");
        std::process::exit(1)
    });
    let mut models: Vec<(String, Vec<u8>)> = Vec::new();
    for path in args {
        let bytes = std::fs::read(&path).unwrap_or_else(|e| {
            eprintln!("{path}: {e}");
            std::process::exit(1)
        });
        models.push((path, bytes));
    }
    if models.is_empty() {
        let calibration = rollout_states(&net, &norm, "static", 20, 1000);
        let meta = ModelMeta {
            actions: ActionTable::PAPER,
            control_period: 0.2,
            provenance: "quant_agreement",
        };
        use WeightWidth::{I8, I16};
        for (label, widths) in [
            ("default widths [I16, I8, I16]", [I16, I8, I16]),
            ("int8 weights everywhere", [I8, I8, I8]),
            ("12-bit weights everywhere", [I16, I16, I16]),
        ] {
            let start = std::time::Instant::now();
            let config = QuantConfig { widths };
            let q = quantise_with(&net, &norm, &calibration, &config).expect("writer");
            let bytes = encode(&q, &meta).expect("encode");
            let name = format!(
                "writer, {label} ({} calibration states, {:.2} s, {} bytes)",
                calibration.len(),
                start.elapsed().as_secs_f64(),
                bytes.len()
            );
            models.push((name, bytes));
        }
    }
    let sets: Vec<(String, Vec<[f32; STATE_LEN]>)> = [
        ("static", 5000),
        ("static", 9000),
        ("dynamic", 5000),
        ("complex", 5000),
    ]
    .into_iter()
    .map(|(scenario, seed)| {
        let states = rollout_states(&net, &norm, scenario, 20, seed);
        (format!("{scenario}@{seed}"), states)
    })
    .collect();
    for (name, bytes) in &models {
        let model = Model::from_bytes(bytes).unwrap_or_else(|e| {
            eprintln!("{name}: {e}");
            std::process::exit(1)
        });
        println!("{name}:");
        for (set, states) in &sets {
            let share = agreement(&net, &norm, &model, states);
            println!("  {set}: {:.2}% of {} states", 100.0 * share, states.len());
        }
    }
}
