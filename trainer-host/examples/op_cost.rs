//! Cost of single libtorch calls at the trainer's sizes, one thread (the figures behind
//! docs/PERFORMANCE.md's "trainer-host updates"): `cargo run --release -p trainer-host --example
//! op_cost`.

use std::time::Instant;

use tch::{Kind, Tensor};

fn time(label: &str, n: u32, mut f: impl FnMut()) {
    let t = Instant::now();
    for _ in 0..n {
        f();
    }
    println!(
        "{label}: {:.2} us",
        t.elapsed().as_secs_f64() * 1e6 / f64::from(n)
    );
}

fn main() {
    tch::set_num_threads(1);
    let opts = (Kind::Float, tch::Device::Cpu);
    let x = Tensor::rand([64, 28], opts);
    let w1 = Tensor::rand([64, 28], opts);
    let b1 = Tensor::rand([64], opts);
    let h = Tensor::rand([64, 64], opts);
    let w2 = Tensor::rand([128, 64], opts);
    let flat = Tensor::rand([11_000], opts);
    let mut m = flat.copy();
    let n = 20_000;
    time("elementwise op on [64, 28] (x + 1)", n, || {
        let _ = &x + 1.0;
    });
    time("narrow (a view)", n, || {
        let _ = x.narrow(1, 0, 5);
    });
    time("linear 64x28 -> 64", n, || {
        let _ = x.linear(&w1, Some(&b1));
    });
    time("mm 64x64 by 64x128", n, || {
        let _ = h.mm(&w2.tr());
    });
    time("sqrt of 11k floats (allocates)", n, || {
        let _ = flat.sqrt();
    });
    time("lerp_ of 11k floats (in place)", n, || {
        let _ = m.lerp_(&flat, 0.1);
    });
}
