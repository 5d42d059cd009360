//! Checkpoints: a safetensors file and the replay's rows in segment files, holding everything a
//! resume needs, written so that a kill at any moment leaves either the old checkpoint or the new
//! one.
//!
//! Tensors of `checkpoint.safetensors`: `online`, `target` (flat network parameters,
//! [`crate::nets::NetKind::layout`] order), `adam_m`, `adam_v` (Adam's moments) and
//! `replay_priorities` (`p^alpha` per transition, prioritized replay only). The header's
//! metadata holds `state`, a JSON [`CheckpointState`] (counters, the generator's position, a
//! CRC-32 of every tensor, the replay's segment files with theirs).
//!
//! The replay rows (`len x ROW` floats, slot order) are cut into segments of [`SEGMENT_ROWS`]
//! rows, each a file of little-endian f32 in `replay/`, named by its index and the step count of
//! the save that wrote it. A save rewrites only the segments whose slots were written since the
//! previous save ([`RowsToSave::written`]): a full buffer of the state with motion is 428 MB, of
//! which 25 episodes touch about 4 MB. Order of a save: the new segment files (each to `.tmp`,
//! synced, renamed), then the main file the same way (the commit), then the files no checkpoint
//! names any more are deleted. Layout version 2 (every row in the main file's `replay_rows`) is
//! still read.

use std::collections::HashMap;
use std::fs;
use std::io::Write;
use std::path::Path;

use safetensors::{Dtype, SafeTensors, tensor::TensorView};
use serde::{Deserialize, Serialize};

/// File name of the checkpoint inside a run directory.
pub const CHECKPOINT_FILE: &str = "checkpoint.safetensors";
/// Version of the checkpoint layout: 3 keeps the replay rows in segment files; 2 (read, never
/// written) held them in the main file.
pub const CHECKPOINT_VERSION: u32 = 3;

/// Rows per replay segment file: 32768 rows of the state with motion are 14 MB.
pub const SEGMENT_ROWS: usize = 1 << 15;

/// Folder of the replay segment files, beside the checkpoint.
pub const REPLAY_DIR: &str = "replay";

/// One replay segment file of a checkpoint.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct SegmentRef {
    /// File name inside [`REPLAY_DIR`].
    pub file: String,
    /// Rows it holds.
    pub rows: usize,
    /// CRC-32 of its bytes.
    pub crc: u32,
}

/// The replay rows as a save sees them.
pub struct RowsToSave<'a> {
    /// The filled rows, slot order (`rows.len()` is a multiple of `row_len`).
    pub rows: &'a [f32],
    /// Floats per row.
    pub row_len: usize,
    /// Rows per segment ([`SEGMENT_ROWS`]; smaller in tests).
    pub segment_rows: usize,
    /// Whether any slot of the range was written since the previous save.
    pub written: &'a dyn Fn(std::ops::Range<usize>) -> bool,
}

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
    /// The replay's segment files, in slot order (none in a version 2 checkpoint).
    #[serde(default)]
    pub replay_segments: Vec<SegmentRef>,
    /// Rows per segment of `replay_segments`.
    #[serde(default)]
    pub segment_rows: usize,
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
    /// Replay rows, flattened (read by [`load`]; a save takes them as [`RowsToSave`]).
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

/// Writes the replay segments `rows` needs that `previous` (the last save's) does not hold, into
/// `dir`; returns every segment of `rows`.
fn write_segments(
    dir: &Path,
    save_id: u64,
    rows: &RowsToSave<'_>,
    previous: &[SegmentRef],
) -> std::io::Result<Vec<SegmentRef>> {
    fs::create_dir_all(dir)?;
    let per = rows.segment_rows.max(1);
    let len = rows.rows.len() / rows.row_len.max(1);
    let mut out = Vec::with_capacity(len.div_ceil(per));
    for (index, start) in (0..len).step_by(per).enumerate() {
        let end = (start + per).min(len);
        match previous.get(index) {
            Some(kept) if kept.rows == end - start && !(rows.written)(start..end) => {
                out.push(kept.clone());
            }
            _ => {
                let bytes = f32_bytes(&rows.rows[start * rows.row_len..end * rows.row_len]);
                let file = format!("rows-{index:05}-{save_id}.f32");
                write_atomically(&dir.join(&file), &bytes)?;
                out.push(SegmentRef {
                    file,
                    rows: end - start,
                    crc: policy_core::model::crc32(&bytes),
                });
            }
        }
    }
    Ok(out)
}

/// Deletes the files of `dir` that no segment of `keep` names (an earlier save's, or a killed
/// save's that never committed). Best effort: a file left over is only disk.
fn prune_segments(dir: &Path, keep: &[SegmentRef]) {
    let Ok(entries) = fs::read_dir(dir) else {
        return;
    };
    for entry in entries.flatten() {
        let name = entry.file_name();
        if !keep.iter().any(|k| name.to_str() == Some(k.file.as_str())) {
            let _ = fs::remove_file(entry.path());
        }
    }
}

/// Serialises a checkpoint (filling in `state.crc` and `state.replay_segments`) and writes it to
/// `path`, the replay rows of `rows` beside it (module docs); `previous` are the segments of the
/// last save of this run (none: every segment is written). Returns the segments it names.
/// `tensors.replay_rows` is not read.
pub fn save(
    path: &Path,
    state: &CheckpointState,
    tensors: &CheckpointTensors,
    rows: &RowsToSave<'_>,
    previous: &[SegmentRef],
) -> Result<Vec<SegmentRef>, CheckpointError> {
    let io = |source| CheckpointError::Io {
        path: path.display().to_string(),
        source,
    };
    let dir = path.with_file_name(REPLAY_DIR);
    let segments = write_segments(&dir, state.total_steps, rows, previous).map_err(io)?;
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
            "replay_priorities",
            Dtype::F64,
            f64_bytes(&tensors.replay_priorities),
            tensors.replay_priorities.len(),
        ),
    ];
    let mut state = state.clone();
    state.version = CHECKPOINT_VERSION;
    state.crc = named
        .iter()
        .map(|(name, _, bytes, _)| (name.to_string(), policy_core::model::crc32(bytes)))
        .collect();
    state.replay_segments = segments.clone();
    state.segment_rows = rows.segment_rows;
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
    write_atomically(path, &bytes).map_err(io)?;
    prune_segments(&dir, &segments);
    Ok(segments)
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
    if !(2..=CHECKPOINT_VERSION).contains(&state.version) {
        return Err(corrupt(format!(
            "layout version {} (this build reads 2 to {CHECKPOINT_VERSION})",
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
    let replay_rows = if state.version == 2 {
        f32s("replay_rows")?
    } else {
        read_segments(&path.with_file_name(REPLAY_DIR), &state.replay_segments).map_err(corrupt)?
    };
    let tensors = CheckpointTensors {
        online: f32s("online")?,
        target: f32s("target")?,
        adam_m: f32s("adam_m")?,
        adam_v: f32s("adam_v")?,
        replay_rows,
        replay_priorities: raw("replay_priorities", Dtype::F64)?
            .chunks_exact(8)
            .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")))
            .collect(),
    };
    Ok((state, tensors))
}

/// The rows of `segments`, read from `dir` and checked, in order.
fn read_segments(dir: &Path, segments: &[SegmentRef]) -> Result<Vec<f32>, String> {
    let mut rows = Vec::new();
    for s in segments {
        let file = dir.join(&s.file);
        let bytes = fs::read(&file).map_err(|e| format!("{}: {e}", file.display()))?;
        if policy_core::model::crc32(&bytes) != s.crc {
            return Err(format!("{} fails its checksum", file.display()));
        }
        if !bytes.len().is_multiple_of(4) {
            return Err(format!("{} is not whole f32 values", file.display()));
        }
        rows.extend(
            bytes
                .chunks_exact(4)
                .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])),
        );
    }
    Ok(rows)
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
                replay_segments: Vec::new(),
                segment_rows: 0,
            },
            CheckpointTensors {
                online: vec![1.0, 2.0],
                target: vec![3.0, 4.0],
                adam_m: vec![0.5, 0.25],
                adam_v: vec![0.125, 0.0],
                replay_rows: (0..10).map(|i| i as f32).collect(),
                replay_priorities: vec![1.0, 0.5, 0.25, 0.125, 2.0],
            },
        )
    }

    /// `tensors`' rows (2 floats a row) as a save takes them, in segments of 2 rows, with the
    /// slots of `written` written since the last save.
    fn rows<'a>(
        tensors: &'a CheckpointTensors,
        written: &'a dyn Fn(std::ops::Range<usize>) -> bool,
    ) -> RowsToSave<'a> {
        RowsToSave {
            rows: &tensors.replay_rows,
            row_len: 2,
            segment_rows: 2,
            written,
        }
    }

    fn scratch(name: &str) -> std::path::PathBuf {
        let dir = std::env::temp_dir().join(format!("ckpt-{name}-{}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        fs::create_dir_all(&dir).unwrap();
        dir
    }

    fn files(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = fs::read_dir(dir.join(REPLAY_DIR))
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn round_trips_and_refuses_corruption() {
        let dir = scratch("round-trip");
        let path = dir.join(CHECKPOINT_FILE);
        let (state, tensors) = sample();
        let segments = save(&path, &state, &tensors, &rows(&tensors, &|_| true), &[]).unwrap();
        // 5 rows in segments of 2: 2 + 2 + 1.
        assert_eq!(
            segments.iter().map(|s| s.rows).collect::<Vec<_>>(),
            [2, 2, 1]
        );
        let (got_state, got) = load(&path).unwrap();
        assert_eq!(got, tensors);
        assert_eq!(got_state.total_steps, 77);
        assert_eq!(got_state.rng_word_pos, state.rng_word_pos);
        assert_eq!(got_state.replay_segments, segments);
        assert!(!dir.join("checkpoint.safetensors.tmp").exists());

        // One flipped byte in a segment file.
        let segment = dir.join(REPLAY_DIR).join(&segments[1].file);
        let mut bytes = fs::read(&segment).unwrap();
        bytes[5] ^= 0x40;
        fs::write(&segment, &bytes).unwrap();
        let e = load(&path).unwrap_err().to_string();
        assert!(
            e.starts_with("corrupt checkpoint") && e.contains("checksum"),
            "{e}"
        );
        bytes[5] ^= 0x40;
        fs::write(&segment, &bytes).unwrap();
        // A missing segment file.
        let missing = dir.join(REPLAY_DIR).join(&segments[2].file);
        let kept = fs::read(&missing).unwrap();
        fs::remove_file(&missing).unwrap();
        let e = load(&path).unwrap_err().to_string();
        assert!(
            e.starts_with("corrupt checkpoint") && e.contains(&segments[2].file),
            "{e}"
        );
        fs::write(&missing, kept).unwrap();

        // One flipped byte in the main file's data.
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

    #[test]
    fn a_save_rewrites_only_the_segments_written_since_the_last_one() {
        let dir = scratch("incremental");
        let path = dir.join(CHECKPOINT_FILE);
        let (mut state, mut tensors) = sample();
        let first = save(&path, &state, &tensors, &rows(&tensors, &|_| true), &[]).unwrap();
        assert_eq!(
            files(&dir),
            [
                "rows-00000-77.f32",
                "rows-00001-77.f32",
                "rows-00002-77.f32"
            ]
        );
        // Slot 3 (segment 1) changes; a sixth row lands in segment 2.
        tensors.replay_rows[6] = -1.0;
        tensors.replay_rows.extend([10.0, 11.0]);
        tensors.replay_priorities.push(0.5);
        state.total_steps = 80;
        let written = |r: std::ops::Range<usize>| r.contains(&3) || r.contains(&5);
        let second = save(&path, &state, &tensors, &rows(&tensors, &written), &first).unwrap();
        assert_eq!(second[0], first[0], "segment 0 is kept as it was");
        assert_eq!(second[2].rows, 2);
        // The old files of segments 1 and 2 are gone, the kept one stays.
        assert_eq!(
            files(&dir),
            [
                "rows-00000-77.f32",
                "rows-00001-80.f32",
                "rows-00002-80.f32"
            ]
        );
        assert_eq!(load(&path).unwrap().1, tensors);

        // A save killed after its segments, before its commit: the checkpoint on disk is still
        // the last committed one, whole, and the next save cleans the strays up.
        state.total_steps = 90;
        tensors.replay_rows[0] = 42.0;
        let touched = |r: std::ops::Range<usize>| r.contains(&0);
        write_segments(
            &dir.join(REPLAY_DIR),
            90,
            &rows(&tensors, &touched),
            &second,
        )
        .unwrap();
        let (_, back) = load(&path).unwrap();
        assert_eq!(back.replay_rows[0], 0.0, "the committed rows");
        assert_eq!(back.replay_rows[6], -1.0);
        assert_eq!(files(&dir).len(), 4, "a stray segment");
        save(&path, &state, &tensors, &rows(&tensors, &touched), &second).unwrap();
        assert_eq!(
            files(&dir),
            [
                "rows-00000-90.f32",
                "rows-00001-80.f32",
                "rows-00002-80.f32"
            ]
        );
        assert_eq!(load(&path).unwrap().1, tensors);
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_version_2_checkpoint_is_still_read() {
        let dir = scratch("v2");
        let path = dir.join(CHECKPOINT_FILE);
        let (mut state, tensors) = sample();
        state.version = 2;
        let named = [
            ("online", Dtype::F32, f32_bytes(&tensors.online)),
            ("target", Dtype::F32, f32_bytes(&tensors.target)),
            ("adam_m", Dtype::F32, f32_bytes(&tensors.adam_m)),
            ("adam_v", Dtype::F32, f32_bytes(&tensors.adam_v)),
            ("replay_rows", Dtype::F32, f32_bytes(&tensors.replay_rows)),
            (
                "replay_priorities",
                Dtype::F64,
                f64_bytes(&tensors.replay_priorities),
            ),
        ];
        state.crc = named
            .iter()
            .map(|(n, _, b)| (n.to_string(), policy_core::model::crc32(b)))
            .collect();
        let views: Vec<(&str, TensorView<'_>)> = named
            .iter()
            .map(|(n, d, b)| {
                let len = b.len() / if *d == Dtype::F64 { 8 } else { 4 };
                (*n, TensorView::new(*d, vec![len], b).unwrap())
            })
            .collect();
        let meta = HashMap::from([("state".to_string(), serde_json::to_string(&state).unwrap())]);
        fs::write(&path, safetensors::serialize(views, Some(meta)).unwrap()).unwrap();
        assert_eq!(load(&path).unwrap().1, tensors);
        fs::remove_dir_all(&dir).unwrap();
    }
}
