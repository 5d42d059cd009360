//! The committed trained model (`models/per-d2mqn-static.*`, see models/README.md): its integer
//! export agrees with its own f32 network on at least 99% of the states the f32 policy visits in
//! greedy rollouts of the scenario it was trained in (20 episodes from seed 5000, apart from the
//! export's calibration rollouts). This is the figure that matters: a fully trained network has Q
//! values near 800 whose top two actions are often within 1 of each other.

use std::path::Path;

use policy_core::{Model, STATE_LEN};

fn models_dir() -> &'static Path {
    Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../models"))
}

#[test]
fn committed_model_acts_like_its_f32_network_on_held_out_states() {
    let bytes = std::fs::read(models_dir().join("per-d2mqn-static.postcard")).unwrap();
    let model = Model::from_bytes(&bytes).unwrap();
    let (float, norm) = trainer_host::export::read_float_safetensors(
        &models_dir().join("per-d2mqn-static.safetensors"),
    )
    .unwrap();
    let scenario = sim_host::load_scenario("static").unwrap();
    let mut env = sim_host::Env::new(scenario, sim_host::EnvParams::default());
    let (mut total, mut agree) = (0usize, 0usize);
    let mut worst = ([0.0f32; STATE_LEN], 0.0f32);
    for episode in 0..20 {
        let mut obs = env.reset(5000 + episode);
        loop {
            let f = float.infer(&norm, &obs.state);
            let i = model.infer(&obs.state).unwrap().action;
            total += 1;
            agree += usize::from(i == f.action);
            let loss = f.q[f.action] - f.q[i];
            if loss > worst.1 {
                worst = (obs.state, loss);
            }
            let step = env.step(f.action);
            if step.terminated || step.truncated {
                break;
            }
            obs = step.obs;
        }
    }
    let share = agree as f64 / total as f64;
    let msg = format!(
        "{agree}/{total} states agree ({:.2}%); largest f32 Q given up by an integer choice {:.3}",
        100.0 * share,
        worst.1
    );
    eprintln!("{msg}");
    assert!(total >= 5000, "{msg}");
    assert!(share >= 0.99, "{msg}");
}
