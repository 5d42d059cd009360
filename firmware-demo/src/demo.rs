//! Host only (feature `std`): a hand-weighted policy written with `policy-core`'s model writer,
//! for bus tests and demos when no trained model is at hand (`firmware-demo --write-demo-model`).
//!
//! The network is a real 28-64-128 dueling model, int8-quantised like a trained one; its weights
//! encode a plain rule instead of a learned one:
//! - steer to the goal: the advantage of action i is `-|theta_g/pi - phi_i/pi|`, with
//!   `phi_i = (i - 2) pi/8` the heading change of action i (docs/SPEC.md section 3), written
//!   with ReLU pairs;
//! - avoid what is close ahead: a ray 0..2 (ahead, left) nearer than 0.5 m pushes to the hardest
//!   right turn, a ray 22..23 (right) to the hardest left turn.
//!
//! It reaches goals on a free line and often collides elsewhere: a model, not a trained policy.

use policy_core::net::{FloatHead, FloatNetwork, HeadKind, Normalisation};
use policy_core::state::{IDX_GOAL_BEARING, IDX_GOAL_DISTANCE, IDX_MIN_INDEX, IDX_MIN_RANGE};
use policy_core::writer::{ModelMeta, WriteError, write_model};
use policy_core::{ActionTable, N_ACTIONS, N_RAYS, STATE_LEN};

/// Distance (m) under which a ray ahead makes the demo policy turn away.
pub const AVOID_DISTANCE: f32 = 0.5;
/// Weight of the avoidance term against the steering term (whose spread is at most 0.5).
const AVOID_GAIN: f32 = 8.0;

/// The demo network (f32, before quantisation).
pub fn demo_network() -> FloatNetwork {
    let mut net = FloatNetwork::zeroed(HeadKind::Dueling);
    let range_scale = 1.0 / Normalisation::<STATE_LEN>::RANGE_MAX;
    // Hidden 0..10: ReLU pairs around each action's heading change (normalised by pi).
    for i in 0..N_ACTIONS {
        let phi = (i as f32 - 2.0) / 8.0;
        net.w1[2 * i][IDX_GOAL_BEARING] = 1.0;
        net.b1[2 * i] = -phi;
        net.w1[2 * i + 1][IDX_GOAL_BEARING] = -1.0;
        net.b1[2 * i + 1] = phi;
    }
    // Hidden 10..13: closeness of rays 0, 1, 2 (ahead, ahead-left); 13..15: rays 22, 23 (right).
    let threshold = AVOID_DISTANCE * range_scale;
    for (unit, ray) in [(10usize, 0usize), (11, 1), (12, 2), (13, 22), (14, 23)] {
        net.w1[unit][ray] = -1.0;
        net.b1[unit] = threshold;
    }
    // Hidden layer 2 copies units 0..15.
    for j in 0..15 {
        net.w2[j][j] = 1.0;
    }
    if let FloatHead::Dueling { wa, .. } = &mut net.head {
        for (i, row) in wa.iter_mut().enumerate() {
            row[2 * i] = -1.0;
            row[2 * i + 1] = -1.0;
        }
        wa[0][10..13].fill(AVOID_GAIN);
        wa[4][13..15].fill(AVOID_GAIN);
    }
    net
}

/// Calibration states covering what the LDS-01 and the scenarios produce: ranges 0.12 to 3.5 m,
/// bearings over (-pi, pi], goal distances to 7 m.
pub fn calibration_states() -> Vec<[f32; STATE_LEN]> {
    let mut states = Vec::new();
    for k in 0..=16 {
        let bearing = -core::f32::consts::PI + k as f32 * core::f32::consts::PI / 8.0;
        for &range in &[0.12f32, 0.5, 1.0, 3.5] {
            let mut s = [3.5f32; STATE_LEN];
            s[..N_RAYS].fill(range);
            s[IDX_GOAL_DISTANCE] = 7.0 * k as f32 / 16.0;
            s[IDX_GOAL_BEARING] = bearing;
            s[IDX_MIN_RANGE] = range;
            s[IDX_MIN_INDEX] = 23.0;
            states.push(s);
        }
    }
    states
}

/// The demo model file (control period 0.2 s, the paper's action table).
pub fn demo_model_bytes() -> Result<Vec<u8>, WriteError> {
    let meta = ModelMeta {
        actions: ActionTable::PAPER,
        control_period: 0.2,
        provenance: "firmware-demo hand-weighted steer-to-goal demo policy (not trained)",
    };
    write_model(
        &demo_network(),
        &Normalisation::default_for_lds01(),
        &calibration_states(),
        &meta,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use policy_core::{LidarLimits, Model, Pose, assemble_state};

    fn act(model: &Model<'_>, ranges: [f32; N_RAYS], goal: (f32, f32)) -> usize {
        let s = assemble_state(&ranges, Pose::default(), goal, &LidarLimits::LDS01);
        model.infer(&s).unwrap().action
    }

    #[test]
    fn demo_model_steers_to_the_goal_and_away_from_what_is_ahead() {
        let bytes = demo_model_bytes().unwrap();
        let model = Model::from_bytes(&bytes).unwrap();
        let free = [3.5f32; N_RAYS];
        assert_eq!(act(&model, free, (1.0, 0.0)), 2);
        assert_eq!(act(&model, free, (0.0, 1.0)), 4);
        assert_eq!(act(&model, free, (0.0, -1.0)), 0);
        assert_eq!(
            act(&model, free, (1.0, 0.35)),
            3,
            "bearing 0.337 rad is nearest pi/8"
        );
        assert_eq!(act(&model, free, (1.0, -0.35)), 1);
        let mut blocked = free;
        blocked[0] = 0.3;
        assert_eq!(
            act(&model, blocked, (1.0, 0.0)),
            0,
            "obstacle ahead: turn right"
        );
        let mut right = free;
        right[23] = 0.25;
        assert_eq!(
            act(&model, right, (1.0, 0.0)),
            4,
            "obstacle on the right: turn left"
        );
        assert_eq!(model.control_period(), 0.2);
    }
}
