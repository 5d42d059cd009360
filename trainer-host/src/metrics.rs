//! `metrics.csv`, a run's per-episode record: its one schema ([`EpisodeMetrics`]), its reader
//! and the repair a resume makes (rows after the checkpoint and a torn last line go). Only
//! [`crate::run`] knows where the file lives; this module knows what is in it.

use std::fs;
use std::path::Path;

use crate::csvio;

/// The file's name in a run folder.
pub const METRICS_FILE: &str = "metrics.csv";

/// `metrics.csv` could not be read or repaired.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum MetricsError {
    /// The file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The error.
        source: std::io::Error,
    },
    /// A row does not fit the schema.
    #[error("{path}: {reason}")]
    Parse {
        /// The file.
        path: String,
        /// What is wrong (one line).
        reason: String,
    },
    /// Fewer whole rows than the checkpoint's episodes.
    #[error(
        "{path}: metrics.csv holds {rows} whole rows but the checkpoint is at episode {episodes_done}"
    )]
    Short {
        /// The file.
        path: String,
        /// Whole rows in order.
        rows: u32,
        /// Episodes the checkpoint holds.
        episodes_done: u32,
    },
}

/// One finished episode: a row of `metrics.csv`, the file's one schema (written through
/// [`crate::run::MetricsLog`], read by [`read`] and [`repair`], and so by `plot` and `compare`). Columns in field order,
/// named by the `rename`s (grouped by prefix); floats with the decimals given.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EpisodeMetrics {
    /// Episode index (0-based).
    pub episode: u32,
    /// Steps in the episode.
    #[serde(rename = "train/steps")]
    pub steps: u32,
    /// Environment steps so far.
    #[serde(rename = "train/total_steps")]
    pub total_steps: u64,
    /// Sum of rewards.
    #[serde(rename = "train/reward", serialize_with = "csvio::fixed::<4, _>")]
    pub reward: f64,
    /// Goals reached.
    #[serde(rename = "train/goals")]
    pub goals: u32,
    /// Ended by a collision.
    #[serde(rename = "train/collision", with = "csvio::bit")]
    pub collision: bool,
    /// Ended by the time limit.
    #[serde(rename = "train/truncated", with = "csvio::bit")]
    pub truncated: bool,
    /// Epsilon used.
    #[serde(rename = "train/epsilon", serialize_with = "csvio::fixed::<6, _>")]
    pub epsilon: f64,
    /// PER beta used.
    #[serde(rename = "train/beta", serialize_with = "csvio::fixed::<6, _>")]
    pub beta: f64,
    /// Mean loss over the episode's updates (NaN when none).
    #[serde(rename = "loss/mean", serialize_with = "csvio::fixed::<6, _>")]
    pub loss: f64,
    /// Mean |delta| over the episode's updates (NaN when none).
    #[serde(rename = "loss/abs_td", serialize_with = "csvio::fixed::<6, _>")]
    pub abs_td: f64,
    /// Training wall time when the episode ended, seconds (cumulative over resumes).
    #[serde(rename = "time/wall_s", serialize_with = "csvio::fixed::<3, _>")]
    pub wall_s: f64,
}

/// Reads `path` (a `metrics.csv`): its episodes, in order.
pub fn read(path: &Path) -> Result<Vec<EpisodeMetrics>, MetricsError> {
    csvio::read(path).map_err(|e| MetricsError::Parse {
        path: path.display().to_string(),
        reason: crate::config::one_line(&e.to_string()),
    })
}

/// Keeps the header and the rows of episodes before `episodes_done` that are whole lines of
/// [`EpisodeMetrics`], byte for byte, dropping later rows (episodes that will be run again) and a
/// torn last line. The file is rewritten only when something is dropped.
pub fn repair(path: &Path, episodes_done: u32) -> Result<(), MetricsError> {
    let io = |source| MetricsError::Io {
        path: path.display().to_string(),
        source,
    };
    let text = match fs::read(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Vec::new(),
        Err(e) => return Err(io(e)),
    };
    let mut reader = csv::Reader::from_reader(text.as_slice());
    let headers = reader.headers().cloned().unwrap_or_default();
    let start = reader.position().byte() as usize;
    let (mut end, mut expected) = (start, 0u32);
    let mut record = csv::StringRecord::new();
    while expected < episodes_done && matches!(reader.read_record(&mut record), Ok(true)) {
        let next = reader.position().byte() as usize;
        let row = record.deserialize::<EpisodeMetrics>(Some(&headers));
        // A row without its line end is torn (a kill mid-write), whatever it parses to.
        if !text[..next].ends_with(b"\n") || row.map(|r| r.episode).ok() != Some(expected) {
            break;
        }
        (end, expected) = (next, expected + 1);
    }
    if expected != episodes_done {
        return Err(MetricsError::Short {
            path: path.display().to_string(),
            rows: expected,
            episodes_done,
        });
    }
    let mut out = csvio::header::<EpisodeMetrics>();
    out.extend_from_slice(&text[start..end]);
    if out != text {
        crate::checkpoint::write_atomically(path, &out).map_err(io)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn episode(episode: u32) -> EpisodeMetrics {
        EpisodeMetrics {
            episode,
            steps: 89,
            total_steps: 89 + u64::from(episode),
            reward: -776.51606,
            goals: 1,
            collision: true,
            truncated: false,
            epsilon: 0.99,
            beta: 0.4,
            loss: 3040.2177824,
            abs_td: 10.9209181,
            wall_s: 0.0161,
        }
    }

    #[test]
    fn metrics_csv_bytes_and_round_trip() {
        let rows = [
            episode(0),
            EpisodeMetrics {
                loss: f64::NAN,
                abs_td: f64::NAN,
                collision: false,
                truncated: true,
                ..episode(1)
            },
        ];
        let bytes = csvio::file(&rows);
        assert_eq!(
            String::from_utf8(bytes.clone()).unwrap(),
            "episode,train/steps,train/total_steps,train/reward,train/goals,train/collision,\
             train/truncated,train/epsilon,train/beta,loss/mean,loss/abs_td,time/wall_s\n\
             0,89,89,-776.5161,1,1,0,0.990000,0.400000,3040.217782,10.920918,0.016\n\
             1,89,90,-776.5161,1,0,1,0.990000,0.400000,NaN,NaN,0.016\n"
        );
        let dir = std::env::temp_dir().join(format!("metrics-csv-{}", std::process::id()));
        fs::create_dir_all(&dir).unwrap();
        fs::write(dir.join(METRICS_FILE), &bytes).unwrap();
        let back = read(&dir.join(METRICS_FILE)).unwrap();
        // What was written, read and written again, is the same bytes.
        assert_eq!(csvio::file(&back), bytes);
        assert_eq!((back[0].reward, back[0].wall_s), (-776.5161, 0.016));
        assert!(back[1].loss.is_nan() && back[1].truncated && !back[1].collision);

        // A resume at episode 1 keeps row 0 as it was and drops row 1 and a torn line.
        let mut torn = bytes.clone();
        torn.extend_from_slice(b"2,17,");
        fs::write(dir.join(METRICS_FILE), &torn).unwrap();
        repair(&dir.join(METRICS_FILE), 1).unwrap();
        assert_eq!(
            fs::read(dir.join(METRICS_FILE)).unwrap(),
            csvio::file(&rows[..1])
        );
        // A last row without its line end is torn even when every column parses.
        let whole = csvio::file(&rows);
        fs::write(dir.join(METRICS_FILE), &whole[..whole.len() - 1]).unwrap();
        let e = repair(&dir.join(METRICS_FILE), 2).unwrap_err();
        assert!(e.to_string().contains("holds 1 whole rows"), "{e}");
        fs::remove_dir_all(&dir).unwrap();
    }
}
