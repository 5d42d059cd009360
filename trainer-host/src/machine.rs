//! The machine a run trained on: its CPU (vendor, model, vector ISA), libtorch and the settings
//! that choose libtorch's and MKL's CPU kernels. The same seed gives other digits on another CPU
//! unless those kernels are pinned ([`pin_kernels`], docs/REPRODUCIBILITY.md), so every training
//! session writes one row to its run directory's `machines.csv` and `compare`'s report lists the
//! machines behind its runs.

use std::io::Write as _;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::csvio;

/// File in a run directory with one [`MachineRecord`] per training session (fresh or resumed).
pub const MACHINES_FILE: &str = "machines.csv";

/// The environment variables that choose libtorch's and MKL's CPU kernels, read when libtorch
/// first uses them: `ATEN_CPU_CAPABILITY` (ATen's vectorised kernels: `default`, `avx2`,
/// `avx512`), `MKL_CBWR` (MKL's conditional numerical reproducibility: `COMPATIBLE`, `AVX2`, ...),
/// `MKL_ENABLE_INSTRUCTIONS`, `ONEDNN_MAX_CPU_ISA` / `DNNL_MAX_CPU_ISA` (oneDNN), the thread
/// counts, and ours, `TURTLENAV_KERNELS` ([`pin_kernels`]).
pub const KERNEL_VARS: [&str; 8] = [
    "TURTLENAV_KERNELS",
    "ATEN_CPU_CAPABILITY",
    "MKL_CBWR",
    "MKL_ENABLE_INSTRUCTIONS",
    "ONEDNN_MAX_CPU_ISA",
    "DNNL_MAX_CPU_ISA",
    "MKL_NUM_THREADS",
    "OMP_NUM_THREADS",
];

/// The kernel settings `TURTLENAV_KERNELS=avx2` makes ([`pin_kernels`]) where the user set none: MKL's conditional numerical
/// reproducibility on its AVX2 code path (correctly rounded vector sqrt, the same on every Intel
/// CPU with AVX2, AVX-512 ones included) and ATen's AVX2 kernels. Measured (docs/REPRODUCIBILITY.md):
/// bit-identical runs on this AVX-512 Xeon and an emulated Haswell, no measurable cost; ignored by
/// MKL on AMD and pre-AVX2 CPUs, which `machines.csv` shows in its `mkl_cnr` column.
pub const PINNED_KERNELS: [(&str, &str); 2] =
    [("MKL_CBWR", "AVX2"), ("ATEN_CPU_CAPABILITY", "avx2")];

/// `TURTLENAV_KERNELS`: `native` (default: libtorch and MKL pick by CPU, as every run made
/// before this option) or `avx2`, which sets each of [`PINNED_KERNELS`] that the environment does
/// not set already (a setting of the user's wins), on CPUs with AVX2 and FMA only: ATen trusts
/// `ATEN_CPU_CAPABILITY` and runs AVX2 code on a CPU without it (SIGILL; seen with `avx512` under
/// an emulated Haswell), and MKL ignores its AVX2 path there anyway. Opt-in, because the pin
/// changes every run's digits on the CPUs where the default is AVX-512 (the tests' calibrated
/// trajectories and the committed results among them).
///
/// # Safety
/// Changes the process environment: call it first thing in `main`, while the process has one
/// thread and before any libtorch call (libtorch and MKL read these once, at first use).
pub unsafe fn pin_kernels() -> Result<(), String> {
    match std::env::var("TURTLENAV_KERNELS").as_deref() {
        Err(std::env::VarError::NotPresent) | Ok("native") => return Ok(()),
        Ok("avx2") => {}
        Ok(other) => {
            return Err(format!(
                "TURTLENAV_KERNELS={other}: expected `native` (the default) or `avx2`"
            ));
        }
        Err(e) => return Err(format!("TURTLENAV_KERNELS: {e}")),
    }
    if !has_avx2_and_fma() {
        return Ok(());
    }
    for (name, value) in PINNED_KERNELS {
        if std::env::var_os(name).is_none() {
            // SAFETY: the caller's contract: no other thread reads or writes the environment.
            unsafe { std::env::set_var(name, value) };
        }
    }
    Ok(())
}

/// The code path MKL's conditional numerical reproducibility is on now, from libtorch's
/// statically linked MKL: `OFF` (no `MKL_CBWR`: MKL picks per CPU), `AUTO` (asked for, or a pin
/// MKL ignored on this CPU), `AVX2`, `COMPATIBLE`, ...; `unknown` where libtorch has no MKL.
pub fn mkl_cnr_mode() -> String {
    // MKL's `mkl_cbwr_get` is not exported by libtorch; its internal twin is. Looked up at run
    // time so that a libtorch without MKL still links.
    // SAFETY: dlsym with a NUL-terminated name; the symbol, when present, is MKL's
    // `int mkl_serv_cbwr_get(int)`, which only reads MKL's settings.
    let code = unsafe {
        let f = libc::dlsym(libc::RTLD_DEFAULT, c"mkl_serv_cbwr_get".as_ptr());
        if f.is_null() {
            return "unknown".into();
        }
        let get: extern "C" fn(i32) -> i32 = std::mem::transmute(f);
        get(1) // MKL_CBWR_BRANCH
    };
    // mkl_cbwr.h's branch values.
    match code {
        0 | 1 => "OFF".into(),
        2 => "AUTO".into(),
        3 => "COMPATIBLE".into(),
        4 => "SSE2".into(),
        6 => "SSSE3".into(),
        7 => "SSE4_1".into(),
        8 => "SSE4_2".into(),
        9 => "AVX".into(),
        10 => "AVX2".into(),
        12 => "AVX512".into(),
        14 => "AVX512_E1".into(),
        other => format!("code {other}"),
    }
}

/// libtorch's version, read by build.rs from the libtorch it linked (`unknown` if it could not).
pub const LIBTORCH_VERSION: &str = env!("TURTLENAV_LIBTORCH_VERSION");

/// One row of `machines.csv`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MachineRecord {
    /// The episode the session started at (0 for a fresh run).
    pub from_episode: u32,
    /// Host name.
    pub host: String,
    /// CPU vendor (`GenuineIntel`, `AuthenticAMD`, ...).
    pub cpu_vendor: String,
    /// CPU model name.
    pub cpu_model: String,
    /// The widest vector ISA the CPU offers: `avx512`, `avx2`, `avx`, `sse4.2` or `other`.
    pub vector_isa: String,
    /// libtorch's version.
    pub libtorch: String,
    /// The set [`KERNEL_VARS`] as `NAME=value` separated by spaces, `none` when none is set.
    pub kernel_settings: String,
    /// The code path MKL actually took ([`mkl_cnr_mode`]); empty in rows written before this
    /// column.
    #[serde(default)]
    pub mkl_cnr: String,
}

impl MachineRecord {
    /// This machine, now, for a session starting at `from_episode`.
    pub fn current(from_episode: u32) -> Self {
        let cpuinfo = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
        let field = |name: &str| {
            cpuinfo
                .lines()
                .find_map(|l| {
                    let (k, v) = l.split_once(':')?;
                    (k.trim() == name).then(|| v.trim().to_string())
                })
                .unwrap_or_else(|| "unknown".into())
        };
        let host = std::fs::read_to_string("/proc/sys/kernel/hostname")
            .map(|h| h.trim().to_string())
            .unwrap_or_else(|_| "unknown".into());
        Self {
            from_episode,
            host,
            cpu_vendor: field("vendor_id"),
            cpu_model: field("model name"),
            vector_isa: vector_isa().into(),
            libtorch: LIBTORCH_VERSION.into(),
            kernel_settings: kernel_settings(),
            mkl_cnr: mkl_cnr_mode(),
        }
    }

    /// What tells two machines' kernels apart: CPU, ISA, libtorch and the kernel settings.
    pub fn kind(&self) -> String {
        format!(
            "{} {} ({}), libtorch {}, kernel settings: {}, MKL code path {}",
            self.cpu_vendor,
            self.cpu_model,
            self.vector_isa,
            self.libtorch,
            self.kernel_settings,
            if self.mkl_cnr.is_empty() {
                "not recorded"
            } else {
                &self.mkl_cnr
            }
        )
    }
}

/// ATen's condition for its AVX2 kernels.
fn has_avx2_and_fma() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// The widest vector ISA of this CPU.
fn vector_isa() -> &'static str {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f") {
            return "avx512";
        }
        if std::arch::is_x86_feature_detected!("avx2") {
            return "avx2";
        }
        if std::arch::is_x86_feature_detected!("avx") {
            return "avx";
        }
        if std::arch::is_x86_feature_detected!("sse4.2") {
            return "sse4.2";
        }
    }
    "other"
}

/// [`MachineRecord::kernel_settings`] of this process.
pub fn kernel_settings() -> String {
    let set: Vec<String> = KERNEL_VARS
        .iter()
        .filter_map(|name| std::env::var(name).ok().map(|v| format!("{name}={v}")))
        .collect();
    if set.is_empty() {
        "none".into()
    } else {
        set.join(" ")
    }
}

/// Appends this machine's row to `run/machines.csv` (with the header if the file is new).
pub fn record(run: &Path, from_episode: u32) -> std::io::Result<()> {
    let path = run.join(MACHINES_FILE);
    let mut bytes = if path.exists() {
        Vec::new()
    } else {
        csvio::header::<MachineRecord>()
    };
    bytes.extend(csvio::rows([&MachineRecord::current(from_episode)]));
    std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&path)?
        .write_all(&bytes)
}

/// The rows of `run/machines.csv` (none when there is none; rows that do not parse are left out).
pub fn read(run: &Path) -> Vec<MachineRecord> {
    let Ok(mut reader) = csv::Reader::from_path(run.join(MACHINES_FILE)) else {
        return Vec::new();
    };
    reader.deserialize().filter_map(Result::ok).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_record_round_trips_through_machines_csv() {
        let dir = std::env::temp_dir().join(format!("machines-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let _ = std::fs::remove_file(dir.join(MACHINES_FILE));
        record(&dir, 0).unwrap();
        record(&dir, 25).unwrap();
        let rows = read(&dir);
        std::fs::remove_dir_all(&dir).unwrap();
        assert_eq!(rows.len(), 2);
        assert_eq!((rows[0].from_episode, rows[1].from_episode), (0, 25));
        assert_eq!(rows[0].kind(), MachineRecord::current(0).kind());
        assert_ne!(rows[0].cpu_model, "");
        assert_ne!(
            rows[0].libtorch, "unknown",
            "build.rs found no libtorch version"
        );
        assert_ne!(rows[0].mkl_cnr, "unknown", "no MKL query in this libtorch");
    }

    /// A row of the first schema (no `mkl_cnr`) still reads.
    #[test]
    fn rows_without_the_mkl_column_still_read() {
        let dir = std::env::temp_dir().join(format!("machines-old-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(
            dir.join(MACHINES_FILE),
            "from_episode,host,cpu_vendor,cpu_model,vector_isa,libtorch,kernel_settings\n\
             0,vm,GenuineIntel,Intel(R) Xeon(R) Processor,avx512,2.15.0+cu132,none\n",
        )
        .unwrap();
        let rows = read(&dir);
        std::fs::remove_dir_all(&dir).unwrap();
        assert_eq!(rows.len(), 1);
        assert!(
            rows[0].kind().ends_with("MKL code path not recorded"),
            "{}",
            rows[0].kind()
        );
    }
}
