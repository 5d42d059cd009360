//! ns per full inference on the host: state assembly from 24 raw ranges, pose and goal, the
//! network, argmax; f32 reference and integer model (on the dispatched kernel: AVX2 where the CPU
//! has it; `--features portable-kernel` for the portable one). Then the integer network alone on
//! both kernels, and loading a model file. Figures go into docs/PERFORMANCE.md.
//!
//! `cargo bench -p policy-core --bench inference -- --warm-up-time 1 --measurement-time 3`

#[path = "../tests/common/mod.rs"]
mod common;

use std::hint::black_box;

use common::{Rng, norm, random_states, trained_looking};
use criterion::{Criterion, criterion_group, criterion_main};
use policy_core::net::HeadKind;
use policy_core::quant::{Codes, network, quantise_input};
use policy_core::writer::{ModelMeta, write_model};
use policy_core::{ActionTable, LidarLimits, Model, N_RAYS, Pose, assemble_state};

fn inference(c: &mut Criterion) {
    let meta = ModelMeta {
        actions: ActionTable::PAPER,
        control_period: 0.2,
        provenance: "bench",
    };
    let mut rng = Rng::new(1);
    let ranges: Vec<[f32; N_RAYS]> = (0..64)
        .map(|_| core::array::from_fn(|_| rng.uniform(0.0, 4.0)))
        .collect();
    let pose = Pose {
        x: 0.3,
        y: -0.2,
        yaw: 0.7,
    };
    let goal = (1.2, 0.6);
    let mut group = c.benchmark_group("inference");
    for kind in [HeadKind::Dueling, HeadKind::Plain] {
        let net = trained_looking(&mut Rng::new(2), kind);
        let bytes = write_model(&net, &norm(), &random_states(3, 1000), &meta).unwrap();
        let model = Model::from_bytes(&bytes).unwrap();
        let n = norm();
        let mut i = 0;
        // The state of the next of the 64 scans, as the robot assembles it every period.
        let next_state = |i: &mut usize| {
            *i = (*i + 1) % ranges.len();
            assemble_state(
                black_box(&ranges[*i]),
                black_box(pose),
                goal,
                &LidarLimits::LDS01,
            )
        };
        group.bench_function(format!("f32/{kind:?}"), |b| {
            b.iter(|| net.infer(&n, &next_state(&mut i)).action)
        });
        group.bench_function(format!("int/{kind:?}"), |b| {
            b.iter(|| model.infer(&next_state(&mut i)).unwrap().action)
        });
    }
    // The three layers alone on one input, both kernels in the same run: the dispatched one
    // (`Model::kernel`: AVX2 on an x86_64 CPU that has it) and the portable reference.
    let net = trained_looking(&mut Rng::new(2), HeadKind::Dueling);
    let bytes = write_model(&net, &norm(), &random_states(3, 1000), &meta).unwrap();
    let model = Model::from_bytes(&bytes).unwrap();
    let x = norm().apply(&random_states(4, 1)[0]);
    let codes = Codes(core::array::from_fn(|i| {
        quantise_input(x[i], 1.0 / model.input_scale())
    }));
    let hidden1 = model.hidden1().expect("a paper-layout model");
    let layers = (hidden1, model.hidden2(), model.head());
    group.bench_function(format!("network/{:?}", model.kernel()), |b| {
        b.iter(|| network(black_box(layers), black_box(&codes)))
    });
    group.bench_function("network/Portable-reference", |b| {
        b.iter(|| {
            let (l1, l2, l3) = black_box(layers);
            let h1 = l1.forward_relu_portable(black_box(&codes));
            l3.accumulate_portable(&l2.forward_relu_portable(&h1))
        })
    });
    group.bench_function("load/from_bytes", |b| {
        let net = trained_looking(&mut Rng::new(2), HeadKind::Dueling);
        let bytes = write_model(&net, &norm(), &random_states(3, 1000), &meta).unwrap();
        b.iter(|| Model::from_bytes(black_box(&bytes)).is_ok())
    });
    group.finish();
}

criterion_group!(benches, inference);
criterion_main!(benches);
