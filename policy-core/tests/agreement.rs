//! The int8 network picks the f32 network's action on at least 99% of states, and on every state
//! where the f32 network has a clear preference (`CLEAR_GAP`: a flip there is a quantisation
//! error, not a near-tie), for freshly initialised and for trained-looking weights, on random
//! states and on a scripted rollout: the agreement target of docs/SPEC.md section 20. Run with
//! `--nocapture` to see the measured agreement.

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

/// A preference is clear when the f32 network's best Q value beats the second by at least this
/// share of its magnitude (at least 1): the criterion of trainer-host's agreement test.
const CLEAR_GAP: f32 = 0.01;

/// How the integer model's actions compare with the f32 network's on a set of states.
struct Agreement {
    /// States, and those on which both choose the same action.
    total: usize,
    same: usize,
    /// States with a clear preference ([`CLEAR_GAP`]), and those of them on which both agree.
    clear: usize,
    clear_same: usize,
    /// The widest relative top-2 gap of a state on which they differ (0 if none).
    widest_flipped_gap: f32,
    /// The f32 network's action histogram.
    hist: [usize; N_ACTIONS],
}

fn agreement(net: &FloatNetwork, model: &Model<'_>, states: &[[f32; STATE_LEN]]) -> Agreement {
    let mut a = Agreement {
        total: states.len(),
        same: 0,
        clear: 0,
        clear_same: 0,
        widest_flipped_gap: 0.0,
        hist: [0; N_ACTIONS],
    };
    for s in states {
        let reference = net.infer(&norm(), s);
        let same = model.infer(s).unwrap().action == reference.action;
        let mut sorted = reference.q;
        sorted.sort_by(|a, b| b.total_cmp(a));
        let gap = (sorted[0] - sorted[1]) / sorted[0].abs().max(1.0);
        a.hist[reference.action] += 1;
        a.same += usize::from(same);
        if gap >= CLEAR_GAP {
            a.clear += 1;
            a.clear_same += usize::from(same);
        }
        if !same {
            a.widest_flipped_gap = a.widest_flipped_gap.max(gap);
        }
    }
    a
}

fn check(name: &str, net: &FloatNetwork, trained: bool) {
    let bytes = write_model(net, &norm(), &calibration(), &META).expect("write");
    let model = Model::from_bytes(&bytes).expect("read");
    for (set, states) in [
        ("10000 random states", random_states(7, 10_000)),
        ("5000 rollout states", rollout(8, 5000)),
    ] {
        let a = agreement(net, &model, &states);
        let msg = format!(
            "{name}, {set}: {:.2}% agree (f32 actions {:?}); clear-preference states (top-2 gap \
             >= {CLEAR_GAP} of |Q|): {}/{} agree; widest gap of a flipped state {:.4}",
            100.0 * a.same as f64 / a.total as f64,
            a.hist,
            a.clear_same,
            a.clear,
            a.widest_flipped_gap,
        );
        println!("agreement {msg}");
        assert!(a.same as f64 >= 0.99 * a.total as f64, "{msg}");
        // Quantisation flips near-ties only (measured: every flipped state has a top-2 gap under
        // 0.8% of |Q|, 59-99% of the states are clear): a clear preference is always kept.
        assert!(
            2 * a.clear >= a.total,
            "too few clear-preference states: {msg}"
        );
        assert_eq!(a.clear_same, a.clear, "{msg}");
        if trained {
            // Non-degenerate: every action is the best one somewhere, none dominates.
            assert!(
                a.hist.iter().all(|&c| c * 50 >= a.total),
                "degenerate policy: {msg}"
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
        let qi = model.infer(&s).unwrap().q;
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
