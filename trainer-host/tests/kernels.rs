//! Kernel pinning (`machine::pin_kernels`, docs/REPRODUCIBILITY.md): each run records its
//! machine and kernel settings in `machines.csv`, a setting of the user's wins over the pin, and a
//! pinned run is bit-identical on another CPU: this Intel CPU natively against the same binary
//! under `qemu-x86_64 -cpu Haswell` (qemu-user, from tools/setup.sh), where MKL, ATen and glibc
//! all see a CPU without AVX-512 and choose their code paths for it.

use std::path::Path;
use std::process::Command;

use trainer_host::machine::{MachineRecord, read};
use trainer_host::train::{EpisodeMetrics, read_checkpoint, read_metrics};

mod common;
use common::{BIN, ok, scratch};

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

#[test]
fn runs_record_the_pinned_kernels_and_a_users_setting_wins() {
    let dir = scratch("kernels-record");
    let pinned = dir.join("pinned");
    let args = train_args(&pinned);
    ok(&args.iter().map(String::as_str).collect::<Vec<_>>());
    let rows = read(&pinned);
    assert_eq!(rows.len(), 1, "one session, one row");
    let row = &rows[0];
    assert!(
        row.kernel_settings.contains("ATEN_CPU_CAPABILITY=avx2")
            && row.kernel_settings.contains("MKL_CBWR=AVX2"),
        "{row:?}"
    );
    if pin_holds_here() {
        assert_eq!(row.mkl_cnr, "AVX2", "{row:?}");
    } else {
        assert!(matches!(row.mkl_cnr.as_str(), "AUTO" | "OFF"), "{row:?}");
    }

    let mine = dir.join("mine");
    let status = Command::new(BIN)
        .args(train_args(&mine))
        .env("ATEN_CPU_CAPABILITY", "default")
        .env("MKL_CBWR", "COMPATIBLE")
        .status()
        .unwrap();
    assert!(status.success());
    let row = &read(&mine)[0];
    assert!(
        row.kernel_settings.contains("ATEN_CPU_CAPABILITY=default")
            && row.kernel_settings.contains("MKL_CBWR=COMPATIBLE"),
        "{row:?}"
    );
    assert_eq!(row.mkl_cnr, "COMPATIBLE", "{row:?}");

    let native = dir.join("native");
    let status = Command::new(BIN)
        .args(train_args(&native))
        .env("TURTLENAV_KERNELS", "native")
        .env_remove("ATEN_CPU_CAPABILITY")
        .env_remove("MKL_CBWR")
        .status()
        .unwrap();
    assert!(status.success());
    let row = &read(&native)[0];
    assert_eq!(row.kernel_settings, "TURTLENAV_KERNELS=native", "{row:?}");
    assert_eq!(row.mkl_cnr, "OFF", "{row:?}");
}

/// ATen runs the kernels `ATEN_CPU_CAPABILITY` names even where the CPU lacks them: the pin is
/// left out on a CPU without AVX2 (an emulated Nehalem), which trains and records no pin (MKL's
/// reproducibility mode off).
#[test]
fn no_pin_on_a_cpu_without_avx2() {
    let dir = scratch("kernels-nehalem");
    let out = dir.join("nehalem");
    let mut args = train_args(&out);
    let episodes = args.iter().position(|a| a == "--episodes").unwrap() + 1;
    args[episodes] = "1".into();
    let status = Command::new("qemu-x86_64")
        .args(["-cpu", "Nehalem", BIN])
        .args(&args)
        .env_remove("ATEN_CPU_CAPABILITY")
        .env_remove("MKL_CBWR")
        .output()
        .expect("qemu-x86_64 (Debian qemu-user, installed by tools/setup.sh)");
    // qemu's warnings about CPU features TCG lacks are noise unless the run fails.
    assert!(
        status.status.success(),
        "trainer-host under qemu-x86_64 -cpu Nehalem: {}",
        String::from_utf8_lossy(&status.stderr)
    );
    let row = &read(&out)[0];
    assert_eq!(row.vector_isa, "sse4.2", "{row:?}");
    assert_eq!(row.kernel_settings, "none", "{row:?}");
    assert_eq!(row.mkl_cnr, "OFF", "{row:?}");
}

#[test]
fn a_pinned_run_is_bit_identical_on_an_emulated_haswell() {
    if !pin_holds_here() {
        eprintln!(
            "skipped: MKL ignores the AVX2 pin on this CPU ({}), so runs differ from an Intel \
             AVX2 CPU's by design (docs/REPRODUCIBILITY.md)",
            MachineRecord::current(0).kind()
        );
        return;
    }
    let dir = scratch("kernels-haswell");
    let native = dir.join("native");
    let emulated = dir.join("haswell");
    ok(&train_args(&native)
        .iter()
        .map(String::as_str)
        .collect::<Vec<_>>());
    let status = Command::new("qemu-x86_64")
        .args(["-cpu", "Haswell", BIN])
        .args(train_args(&emulated))
        .output()
        .expect("qemu-x86_64 (Debian qemu-user, installed by tools/setup.sh)");
    assert!(
        status.status.success(),
        "trainer-host under qemu-x86_64 -cpu Haswell: {}",
        String::from_utf8_lossy(&status.stderr)
    );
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
