//! Runs a model's int8 network on 100 fixed pseudo-random states, for exact instruction counts per
//! inference under QEMU's TCG plugin (`tools/aarch64/measure-neon.sh`; the Cortex-M7's are
//! `tools/qemu/measure-m7.sh`). `infer_once` is the measured function, `infer_all` its one
//! caller; both stay out of line so the plugin can see their addresses.
//!
//! Usage: `inference_loop MODEL.postcard`; prints one JSON object on a line, the kernel and a
//! checksum of the actions: `{"kernel":"Neon","checksum":N,"states":100}` (tools/qemu/figures.py
//! reads it).

use policy_core::Model;
use policy_core::splitmix::SplitMix64;
use policy_core::state::STATE_LEN;

#[inline(never)]
fn infer_once(model: &Model<'_>, state: &[f32; STATE_LEN]) -> usize {
    model.infer(state).map_or(usize::MAX, |i| i.action)
}

#[inline(never)]
fn infer_all(model: &Model<'_>, states: &[[f32; STATE_LEN]]) -> usize {
    states
        .iter()
        .map(|s| core::hint::black_box(infer_once(model, core::hint::black_box(s))))
        .fold(0, |acc, a| acc.wrapping_mul(5).wrapping_add(a))
}

fn main() {
    let path = std::env::args()
        .nth(1)
        .expect("usage: inference_loop MODEL.postcard");
    let bytes = std::fs::read(&path).expect("readable model");
    let model = Model::from_bytes(&bytes).expect("a valid model");
    let mut rng = SplitMix64::new(2026);
    let states: Vec<[f32; STATE_LEN]> = (0..100)
        .map(|_| {
            let mut s = [0.0; STATE_LEN];
            for r in &mut s[..24] {
                *r = rng.uniform(0.12, 3.5);
            }
            s[24] = rng.uniform(0.0, 4.0);
            s[25] = rng.uniform(-core::f32::consts::PI, core::f32::consts::PI);
            s[26] = s[..24].iter().copied().fold(f32::INFINITY, f32::min);
            s[27] = rng.below(24) as f32;
            s
        })
        .collect();
    let checksum = infer_all(&model, &states);
    println!(
        r#"{{"kernel":"{:?}","checksum":{checksum},"states":{}}}"#,
        model.kernel(),
        states.len()
    );
}
