//! The int8 network picks the f32 network's action on at least 99% of states (issue 2), for
//! freshly initialised and for trained-looking weights, on random states and on a scripted
//! rollout. Run with `--nocapture` to see the measured agreement.

mod common;

use common::{Rng, norm, random_states, rollout, torch_default, trained_looking};
use policy_core::net::{FloatNetwork, HeadKind};
use policy_core::writer::{ModelMeta, write_model};
use policy_core::{ActionTable, Model, N_ACTIONS, STATE_LEN};

const META: ModelMeta<'static> = ModelMeta {
    actions: ActionTable::PAPER,
    control_period: 0.2,
    provenance: "policy-core tests/agreement.rs",
};

/// Calibration states: random states and rollout states from seeds the evaluation never uses.
fn calibration() -> Vec<[f32; STATE_LEN]> {
    let mut states = random_states(101, 1000);
    states.extend(rollout(102, 1000));
    states
}

/// Share of `states` on which both networks choose the same action, and the f32 network's
/// action histogram.
fn agreement(
    net: &FloatNetwork,
    model: &Model<'_>,
    states: &[[f32; STATE_LEN]],
) -> (f64, [usize; N_ACTIONS]) {
    let mut same = 0;
    let mut hist = [0; N_ACTIONS];
    for s in states {
        let reference = net.infer(&norm(), s).action;
        hist[reference] += 1;
        same += usize::from(model.infer(s).action == reference);
    }
    (same as f64 / states.len() as f64, hist)
}

fn check(name: &str, net: &FloatNetwork, trained: bool) {
    let bytes = write_model(net, &norm(), &calibration(), &META).expect("write");
    let model = Model::from_bytes(&bytes).expect("read");
    for (set, states) in [
        ("10000 random states", random_states(7, 10_000)),
        ("5000 rollout states", rollout(8, 5000)),
    ] {
        let (share, hist) = agreement(net, &model, &states);
        println!(
            "agreement {name}, {set}: {:.2}% (f32 actions {hist:?})",
            100.0 * share
        );
        assert!(
            share >= 0.99,
            "{name} on {set}: int8 agrees on {:.2}% of states",
            100.0 * share
        );
        if trained {
            // Non-degenerate: every action is the best one somewhere, none dominates.
            let n = states.len();
            assert!(
                hist.iter().all(|&c| c * 50 >= n),
                "{name} on {set}: degenerate policy {hist:?}"
            );
        }
    }
}

#[test]
fn int8_agrees_with_f32_for_default_init_dueling() {
    check(
        "torch-default dueling",
        &torch_default(&mut Rng::new(1), HeadKind::Dueling),
        false,
    );
}

#[test]
fn int8_agrees_with_f32_for_default_init_plain() {
    check(
        "torch-default plain",
        &torch_default(&mut Rng::new(2), HeadKind::Plain),
        false,
    );
}

#[test]
fn int8_agrees_with_f32_for_trained_looking_dueling() {
    check(
        "trained-looking dueling",
        &trained_looking(&mut Rng::new(3), HeadKind::Dueling),
        true,
    );
}

#[test]
fn int8_agrees_with_f32_for_trained_looking_plain() {
    check(
        "trained-looking plain",
        &trained_looking(&mut Rng::new(4), HeadKind::Plain),
        true,
    );
}

#[test]
fn int8_q_values_track_f32_q_values() {
    // Beyond the argmax: Q values of the trained-looking dueling network agree to a small fraction
    // of their spread.
    let net = trained_looking(&mut Rng::new(5), HeadKind::Dueling);
    let bytes = write_model(&net, &norm(), &calibration(), &META).unwrap();
    let model = Model::from_bytes(&bytes).unwrap();
    let mut worst = 0.0f32;
    let mut spread = 0.0f32;
    for s in rollout(9, 2000) {
        let q = net.forward(&norm(), &s);
        let qi = model.infer(&s).q;
        spread = spread.max(
            q.iter().fold(f32::MIN, |m, &v| m.max(v)) - q.iter().fold(f32::MAX, |m, &v| m.min(v)),
        );
        worst = worst.max(
            q.iter()
                .zip(&qi)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f32::max),
        );
    }
    println!(
        "largest |Q_int8 - Q_f32| on 2000 rollout states: {worst:.4} (largest Q spread {spread:.2})"
    );
    assert!(
        spread > 2.0,
        "Q barely depends on the state: spread {spread}"
    );
    assert!(
        worst < 0.05 * spread,
        "int8 Q off by {worst} for a spread of {spread}"
    );
}
