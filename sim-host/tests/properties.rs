//! Properties over random poses and headings (proptest).

use policy_core::state::{IDX_MIN_RANGE, Pose};
use proptest::prelude::*;
use sim_host::reward::yaw_reward;
use sim_host::scenario::BUILTIN;
use sim_host::{Env, EnvParams, Scenario};

fn quiet_env(name: &str) -> Env {
    Env::new(
        Scenario::builtin(name).unwrap(),
        EnvParams {
            scan: sim_host::ScanModel {
                noise_sd: 0.0,
                ..sim_host::ScanModel::PAPER
            },
            ..EnvParams::default()
        },
    )
}

/// Wherever the robot is put (inside a wall or cylinder included), in every builtin scenario, a
/// disc that overlaps a shape reads `d_o` below the collision distance, and every range is in
/// [MIN_HIT, 3.5]: 400 poses a scenario from a seeded generator, the overlapping ones counted so
/// that the check is known to have run in every scenario.
#[test]
fn an_overlapping_disc_always_reads_a_collision() {
    use rand::{RngExt, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    for (scenario, _) in BUILTIN {
        let mut env = quiet_env(scenario);
        let (x0, y0, x1, y1) = env.scenario().bounds();
        let mut overlaps = 0;
        for _ in 0..400 {
            let (fx, fy): (f32, f32) = (rng.random(), rng.random());
            let yaw = rng.random_range(-3.2f32..3.2);
            let pose = Pose {
                x: x0 + fx * (x1 - x0),
                y: y0 + fy * (y1 - y0),
                yaw,
            };
            let obs = env.set_pose(pose);
            assert!(
                obs.ranges.iter().all(|&r| (1e-4..=3.5).contains(&r)),
                "{scenario}: {:?}",
                obs.ranges
            );
            if env.world().robot_clearance(obs.pose) <= 0.0 {
                overlaps += 1;
                assert!(
                    obs.state[IDX_MIN_RANGE] < env.params().collision_distance,
                    "{scenario} {pose:?}: d_o {}",
                    obs.state[IDX_MIN_RANGE]
                );
            }
        }
        assert!(overlaps > 0, "{scenario}: no pose overlapped a shape");
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(400))]

    /// The yaw term is in [-1, 1], mirror-symmetric (goal on the left for a left turn = goal on
    /// the right for the matching right turn), and best for the action aimed nearest the goal.
    #[test]
    fn yaw_term_is_bounded_symmetric_and_prefers_the_goal(theta in -core::f32::consts::PI..core::f32::consts::PI, i in 0usize..5) {
        let r = yaw_reward(theta, i);
        prop_assert!((-1.0..=1.0).contains(&r));
        prop_assert!((r - yaw_reward(-theta, 4 - i)).abs() < 1e-5);
        let best = (0..5).max_by(|&a, &b| yaw_reward(theta, a).total_cmp(&yaw_reward(theta, b))).unwrap();
        let aimed = ((theta / (core::f32::consts::PI / 8.0)).round() + 2.0).clamp(0.0, 4.0) as usize;
        prop_assert!((yaw_reward(theta, best) - yaw_reward(theta, aimed)).abs() < 1e-5);
    }
}
