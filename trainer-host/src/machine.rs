//! The machine a run trained on: its CPU (vendor, model, vector ISA), libtorch and the settings
//! that choose libtorch's and MKL's CPU kernels. The same seed gives other digits on another CPU
//! unless those kernels are pinned ([`KERNEL_VARS`]), so every training session writes one row to
//! its run directory's `machines.csv` and `compare`'s report lists the machines behind its runs.

use std::io::Write as _;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::csvio;

/// File in a run directory with one [`MachineRecord`] per training session (fresh or resumed).
pub const MACHINES_FILE: &str = "machines.csv";

/// The environment variables that choose libtorch's and MKL's CPU kernels, read when libtorch
/// first uses them: `ATEN_CPU_CAPABILITY` (ATen's vectorised kernels: `default`, `avx2`,
/// `avx512`), `MKL_CBWR` (MKL's conditional numerical reproducibility: `COMPATIBLE`, `AVX2`, ...),
/// `MKL_ENABLE_INSTRUCTIONS`, `ONEDNN_MAX_CPU_ISA` / `DNNL_MAX_CPU_ISA` (oneDNN), and the thread
/// counts.
pub const KERNEL_VARS: [&str; 7] = [
    "ATEN_CPU_CAPABILITY",
    "MKL_CBWR",
    "MKL_ENABLE_INSTRUCTIONS",
    "ONEDNN_MAX_CPU_ISA",
    "DNNL_MAX_CPU_ISA",
    "MKL_NUM_THREADS",
    "OMP_NUM_THREADS",
];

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
        }
    }

    /// What tells two machines' kernels apart: CPU, ISA, libtorch and the kernel settings.
    pub fn kind(&self) -> String {
        format!(
            "{} {} ({}), libtorch {}, kernel settings: {}",
            self.cpu_vendor, self.cpu_model, self.vector_isa, self.libtorch, self.kernel_settings
        )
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
    }
}
