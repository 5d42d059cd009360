//! Checkpoints: one safetensors file holding everything a resume needs, written atomically.
//!
//! Tensors: `online`, `target` (flat network parameters, [`crate::nets::NetKind::layout`] order),
//! `adam_m`, `adam_v` (Adam's moments), `replay_rows` (`len x ROW` transitions) and
//! `replay_priorities` (`p^alpha` per transition, prioritized replay only). The header's
//! metadata holds `state`, a JSON [`CheckpointState`] (counters, the generator's position, a
//! CRC-32 of every tensor). The file is written to `NAME.tmp`, synced, then renamed over `NAME`,
//! so a kill at any moment leaves either the old checkpoint or the new one.

use std::collections::HashMap;
use std::fs;
use std::io::Write;
use std::path::Path;

use safetensors::{Dtype, SafeTensors, tensor::TensorView};
use serde::{Deserialize, Serialize};

/// File name of the checkpoint inside a run directory.
pub const CHECKPOINT_FILE: &str = "checkpoint.safetensors";
/// Version of the checkpoint layout.
pub const CHECKPOINT_VERSION: u32 = 2;

/// Counters and settings saved with the tensors.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CheckpointState {
    /// Layout version ([`CHECKPOINT_VERSION`]).
    pub version: u32,
    /// Algorithm name.
    pub algo: String,
    /// Network head, `plain` or `dueling`.
    pub net: String,
    /// Episodes completed (the next episode's index).
    pub episodes_done: u32,
    /// Environment steps taken.
    pub total_steps: u64,
    /// Gradient steps taken (= Adam's step count).
    pub updates: u64,
    /// Seed of the agent's ChaCha8 generator, hex.
    pub rng_seed: String,
    /// Stream of the generator.
    pub rng_stream: u64,
    /// Word position of the generator (u128 as a decimal string).
    pub rng_word_pos: String,
    /// Next replay slot to write.
    pub replay_next: usize,
    /// Largest priority seen (new transitions get it).
    pub replay_max_priority: f64,
    /// Training wall time so far, seconds (summed over resumes).
    pub wall_s: f64,
    /// CRC-32 of each tensor's bytes, by name.
    pub crc: HashMap<String, u32>,
}

/// The tensors of a checkpoint, on the host.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct CheckpointTensors {
    /// Online network parameters.
    pub online: Vec<f32>,
    /// Target network parameters.
    pub target: Vec<f32>,
    /// Adam first moment.
    pub adam_m: Vec<f32>,
    /// Adam second moment.
    pub adam_v: Vec<f32>,
    /// Replay rows, flattened.
    pub replay_rows: Vec<f32>,
    /// Replay priorities (`p^alpha`).
    pub replay_priorities: Vec<f64>,
}

/// A checkpoint that cannot be written or read.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CheckpointError {
    /// The file could not be read or written.
    #[error("checkpoint {path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The file is not a checkpoint of this layout, or its contents do not check out.
    #[error("corrupt checkpoint {path}: {reason}")]
    Corrupt {
        /// The file.
        path: String,
        /// What is wrong.
        reason: String,
    },
}

fn f32_bytes(v: &[f32]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

fn f64_bytes(v: &[f64]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

/// Writes `path` atomically: `path.tmp`, fsync, rename, fsync of the directory.
pub fn write_atomically(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = Path::new(&tmp);
    {
        let mut f = fs::File::create(tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
    }
    fs::rename(tmp, path)?;
    if let Some(dir) = path.parent() {
        let dir = if dir.as_os_str().is_empty() {
            Path::new(".")
        } else {
            dir
        };
        if let Ok(d) = fs::File::open(dir) {
            let _ = d.sync_all();
        }
    }
    Ok(())
}

/// Serialises a checkpoint (filling in `state.crc`) and writes it atomically to `path`.
pub fn save(
    path: &Path,
    state: &CheckpointState,
    tensors: &CheckpointTensors,
) -> Result<(), CheckpointError> {
    let named: Vec<(&str, Dtype, Vec<u8>, usize)> = vec![
        (
            "online",
            Dtype::F32,
            f32_bytes(&tensors.online),
            tensors.online.len(),
        ),
        (
            "target",
            Dtype::F32,
            f32_bytes(&tensors.target),
            tensors.target.len(),
        ),
        (
            "adam_m",
            Dtype::F32,
            f32_bytes(&tensors.adam_m),
            tensors.adam_m.len(),
        ),
        (
            "adam_v",
            Dtype::F32,
            f32_bytes(&tensors.adam_v),
            tensors.adam_v.len(),
        ),
        (
            "replay_rows",
            Dtype::F32,
            f32_bytes(&tensors.replay_rows),
            tensors.replay_rows.len(),
        ),
        (
            "replay_priorities",
            Dtype::F64,
            f64_bytes(&tensors.replay_priorities),
            tensors.replay_priorities.len(),
        ),
    ];
    let mut state = state.clone();
    state.crc = named
        .iter()
        .map(|(name, _, bytes, _)| (name.to_string(), policy_core::model::crc32(bytes)))
        .collect();
    let views: Vec<(&str, TensorView<'_>)> = named
        .iter()
        .map(|(name, dtype, bytes, len)| {
            (
                *name,
                TensorView::new(*dtype, vec![*len], bytes).expect("sizes match"),
            )
        })
        .collect();
    let mut meta = HashMap::new();
    meta.insert(
        "state".to_string(),
        serde_json::to_string(&state).expect("state serialises"),
    );
    let bytes =
        safetensors::serialize(views, Some(meta)).map_err(|e| CheckpointError::Corrupt {
            path: path.display().to_string(),
            reason: e.to_string(),
        })?;
    write_atomically(path, &bytes).map_err(|source| CheckpointError::Io {
        path: path.display().to_string(),
        source,
    })
}

/// Reads and checks a checkpoint.
pub fn load(path: &Path) -> Result<(CheckpointState, CheckpointTensors), CheckpointError> {
    let shown = path.display().to_string();
    let bytes = fs::read(path).map_err(|source| CheckpointError::Io {
        path: shown.clone(),
        source,
    })?;
    let corrupt = |reason: String| CheckpointError::Corrupt {
        path: shown.clone(),
        reason,
    };
    let (_, header) = SafeTensors::read_metadata(&bytes).map_err(|e| corrupt(e.to_string()))?;
    let file = SafeTensors::deserialize(&bytes).map_err(|e| corrupt(e.to_string()))?;
    let state_json = header
        .metadata()
        .as_ref()
        .and_then(|m| m.get("state"))
        .ok_or_else(|| corrupt("no state in the header".into()))?;
    let state: CheckpointState =
        serde_json::from_str(state_json).map_err(|e| corrupt(format!("state: {e}")))?;
    if state.version != CHECKPOINT_VERSION {
        return Err(corrupt(format!(
            "layout version {} (this build reads {CHECKPOINT_VERSION})",
            state.version
        )));
    }
    let raw = |name: &str, dtype: Dtype| -> Result<&[u8], CheckpointError> {
        let view = file
            .tensor(name)
            .map_err(|_| corrupt(format!("no tensor {name}")))?;
        if view.dtype() != dtype {
            return Err(corrupt(format!("tensor {name} is {:?}", view.dtype())));
        }
        let crc = policy_core::model::crc32(view.data());
        if state.crc.get(name) != Some(&crc) {
            return Err(corrupt(format!("tensor {name} fails its checksum")));
        }
        Ok(view.data())
    };
    let f32s = |name: &str| -> Result<Vec<f32>, CheckpointError> {
        Ok(raw(name, Dtype::F32)?
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect())
    };
    let tensors = CheckpointTensors {
        online: f32s("online")?,
        target: f32s("target")?,
        adam_m: f32s("adam_m")?,
        adam_v: f32s("adam_v")?,
        replay_rows: f32s("replay_rows")?,
        replay_priorities: raw("replay_priorities", Dtype::F64)?
            .chunks_exact(8)
            .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")))
            .collect(),
    };
    Ok((state, tensors))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> (CheckpointState, CheckpointTensors) {
        (
            CheckpointState {
                version: CHECKPOINT_VERSION,
                algo: "per-d2mqn".into(),
                net: "dueling".into(),
                episodes_done: 3,
                total_steps: 77,
                updates: 14,
                rng_seed: "00".repeat(32),
                rng_stream: 0,
                rng_word_pos: "12345678901234567890123".into(),
                replay_next: 2,
                replay_max_priority: 3.5,
                wall_s: 1.25,
                crc: HashMap::new(),
            },
            CheckpointTensors {
                online: vec![1.0, 2.0],
                target: vec![3.0, 4.0],
                adam_m: vec![0.5, 0.25],
                adam_v: vec![0.125, 0.0],
                replay_rows: vec![9.0; 10],
                replay_priorities: vec![1.0, 0.5],
            },
        )
    }

    #[test]
    fn round_trips_and_refuses_corruption() {
        let dir = std::env::temp_dir().join(format!("ckpt-test-{}", std::process::id()));
        fs::create_dir_all(&dir).unwrap();
        let path = dir.join(CHECKPOINT_FILE);
        let (state, tensors) = sample();
        save(&path, &state, &tensors).unwrap();
        let (got_state, got) = load(&path).unwrap();
        assert_eq!(got, tensors);
        assert_eq!(got_state.total_steps, 77);
        assert_eq!(got_state.rng_word_pos, state.rng_word_pos);
        assert!(!dir.join("checkpoint.safetensors.tmp").exists());

        // One flipped byte in the data.
        let mut bytes = fs::read(&path).unwrap();
        let last = bytes.len() - 3;
        bytes[last] ^= 0x40;
        fs::write(&path, &bytes).unwrap();
        let e = load(&path).unwrap_err().to_string();
        assert!(
            e.starts_with("corrupt checkpoint") && e.contains("checksum"),
            "{e}"
        );
        // A truncated file.
        fs::write(&path, &bytes[..bytes.len() / 2]).unwrap();
        let e = load(&path).unwrap_err().to_string();
        assert!(
            e.starts_with("corrupt checkpoint") && !e.contains('\n'),
            "{e}"
        );
        fs::remove_dir_all(&dir).unwrap();
    }
}
