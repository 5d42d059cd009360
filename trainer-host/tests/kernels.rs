//! Kernel pinning (`machine::pin_kernels`, docs/REPRODUCIBILITY.md): each run records its
//! machine and kernel settings in `machines.csv`; `TURTLENAV_KERNELS=avx2` pins (a setting of the
//! user's wins, a bad value is refused), and a pinned run is bit-identical on another CPU: this
//! Intel CPU natively against the same binary under `qemu-x86_64 -cpu Haswell` (qemu-user, from
//! tools/setup.sh), where MKL, ATen and glibc all see a CPU without AVX-512 and choose their code
//! paths for it.

use std::path::Path;
use std::process::Command;

use trainer_host::machine::{MachineRecord, read};
use trainer_host::metrics::EpisodeMetrics;
use trainer_host::run::{read_checkpoint, read_metrics};

mod common;
use common::{BIN, scratch};

fn train_args(out: &Path) -> Vec<String> {
    [
        "train",
        "--scenario",
        "static",
        "--algo",
        "per-d2mqn",
        "--episodes",
        "3",
        "--seed",
        "1",
        "--quiet",
        "--out",
    ]
    .map(String::from)
    .into_iter()
    .chain([out.display().to_string()])
    .collect()
}

/// Whether MKL honours `MKL_CBWR=AVX2` here: Intel CPUs with AVX2 (measured: it is ignored on
/// AMD and pre-AVX2 CPUs, docs/REPRODUCIBILITY.md).
fn pin_holds_here() -> bool {
    let me = MachineRecord::current(0);
    me.cpu_vendor == "GenuineIntel" && matches!(me.vector_isa.as_str(), "avx2" | "avx512")
}

/// Trains [`train_args`] into `out` with the kernel variables cleared but for `env`, natively or
/// under `qemu-x86_64 -cpu CPU`; asserts success (qemu's warnings about CPU features TCG lacks are
/// shown only when the run fails).
fn train_with(out: &Path, env: &[(&str, &str)], cpu: Option<&str>) {
    let mut cmd = match cpu {
        Some(cpu) => {
            let mut c = Command::new("qemu-x86_64");
            c.args(["-cpu", cpu, BIN]);
            c
        }
        None => Command::new(BIN),
    };
    for name in trainer_host::machine::KERNEL_VARS {
        cmd.env_remove(name);
    }
    let output = cmd
        .args(train_args(out))
        .envs(env.iter().copied())
        .output()
        .expect("runs trainer-host (under qemu-x86_64: Debian qemu-user, from tools/setup.sh)");
    assert!(
        output.status.success(),
        "trainer-host {env:?} on {cpu:?}: {}",
        String::from_utf8_lossy(&output.stderr)
    );
}

#[test]
fn runs_record_their_kernels_the_pin_is_opt_in_and_a_users_setting_wins() {
    let dir = scratch("kernels-record");
    let default = dir.join("default");
    train_with(&default, &[], None);
    let rows = read(&default);
    assert_eq!(rows.len(), 1, "one session, one row");
    assert_eq!(rows[0].kernel_settings, "none", "{:?}", rows[0]);
    assert_eq!(rows[0].mkl_cnr, "OFF", "{:?}", rows[0]);

    let pinned = dir.join("pinned");
    train_with(&pinned, &[("TURTLENAV_KERNELS", "avx2")], None);
    let row = &read(&pinned)[0];
    if pin_holds_here() {
        assert_eq!(
            row.kernel_settings, "TURTLENAV_KERNELS=avx2 ATEN_CPU_CAPABILITY=avx2 MKL_CBWR=AVX2",
            "{row:?}"
        );
        assert_eq!(row.mkl_cnr, "AVX2", "{row:?}");
    } else {
        assert!(matches!(row.mkl_cnr.as_str(), "AUTO" | "OFF"), "{row:?}");
    }

    let mine = dir.join("mine");
    train_with(
        &mine,
        &[
            ("TURTLENAV_KERNELS", "avx2"),
            ("ATEN_CPU_CAPABILITY", "default"),
            ("MKL_CBWR", "COMPATIBLE"),
        ],
        None,
    );
    let row = &read(&mine)[0];
    assert_eq!(
        row.kernel_settings,
        "TURTLENAV_KERNELS=avx2 ATEN_CPU_CAPABILITY=default MKL_CBWR=COMPATIBLE",
        "{row:?}"
    );
    assert_eq!(row.mkl_cnr, "COMPATIBLE", "{row:?}");

    let bad = Command::new(BIN)
        .args(train_args(&dir.join("bad")))
        .env("TURTLENAV_KERNELS", "fast")
        .output()
        .unwrap();
    assert!(!bad.status.success());
    assert_eq!(
        String::from_utf8_lossy(&bad.stderr).trim(),
        "error: TURTLENAV_KERNELS=fast: expected `native` (the default) or `avx2`"
    );
    assert!(
        !dir.join("bad").exists(),
        "a refused run wrote its directory"
    );
}

/// ATen runs the kernels `ATEN_CPU_CAPABILITY` names even where the CPU lacks them: the pin is
/// left out on a CPU without AVX2 (an emulated Nehalem), which trains and records no pin (MKL's
/// reproducibility mode off).
#[test]
fn no_pin_on_a_cpu_without_avx2() {
    let dir = scratch("kernels-nehalem");
    let out = dir.join("nehalem");
    train_with(&out, &[("TURTLENAV_KERNELS", "avx2")], Some("Nehalem"));
    let row = &read(&out)[0];
    assert_eq!(row.vector_isa, "sse4.2", "{row:?}");
    assert_eq!(row.kernel_settings, "TURTLENAV_KERNELS=avx2", "{row:?}");
    assert_eq!(row.mkl_cnr, "OFF", "{row:?}");
}

#[test]
fn a_pinned_run_is_bit_identical_on_an_emulated_haswell() {
    if !pin_holds_here() {
        common::skip(
            "kernels::a_pinned_run_is_bit_identical_on_an_emulated_haswell",
            &format!(
                "MKL ignores the AVX2 pin on this CPU ({}), so runs differ from an Intel AVX2 \
                 CPU's by design (docs/REPRODUCIBILITY.md)",
                MachineRecord::current(0).kind()
            ),
        );
        return;
    }
    let dir = scratch("kernels-haswell");
    let native = dir.join("native");
    let emulated = dir.join("haswell");
    let pin = [("TURTLENAV_KERNELS", "avx2")];
    train_with(&native, &pin, None);
    train_with(&emulated, &pin, Some("Haswell"));
    let rows = |dir: &Path| -> Vec<EpisodeMetrics> {
        read_metrics(dir)
            .unwrap()
            .into_iter()
            .map(|r| EpisodeMetrics { wall_s: 0.0, ..r })
            .collect()
    };
    let (a, b) = (rows(&native), rows(&emulated));
    assert!(
        a.iter().any(|r| r.loss > 0.0),
        "no gradient step in the compared episodes"
    );
    // As metrics.csv writes them (an episode without updates has a NaN loss).
    assert_eq!(
        String::from_utf8(trainer_host::csvio::rows(&a)).unwrap(),
        String::from_utf8(trainer_host::csvio::rows(&b)).unwrap(),
        "metrics differ between the CPUs"
    );
    let (_, ta) = read_checkpoint(&native).unwrap();
    let (_, tb) = read_checkpoint(&emulated).unwrap();
    let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&ta.online), bits(&tb.online), "online weights differ");
    assert_eq!(bits(&ta.target), bits(&tb.target), "target weights differ");
}
