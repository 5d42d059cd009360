//! The run folder: the one type ([`RunDir`]) that knows its files, and the one place that decides
//! whether a folder may be created, resumed or started again.
//!
//! ```text
//! RUN/
//! ├── config.toml              the resolved TrainConfig; written when the run is created, and
//! │                            rewritten only when a resume extends `episodes`
//! ├── metrics.csv              one EpisodeMetrics row per finished episode (crate::metrics)
//! ├── events.out.tfevents.*    the same rows as TensorBoard scalars, rebuilt from metrics.csv
//! │                            at every start (crate::tensorboard)
//! ├── checkpoint.safetensors   the latest checkpoint: networks, Adam, replay priorities,
//! │                            generator, counters (crate::checkpoint); its presence means "a
//! │                            run is here"
//! ├── replay/rows-*.f32        the checkpoint's replay rows, in segments it names
//! ├── machines.csv             one row per start or resume: CPU, ISA, libtorch, kernel settings
//! │                            (crate::machine)
//! │   written by other commands, never read here:
//! ├── policy.postcard          `export`'s model (and policy.safetensors), where asked
//! └── compare.json             `compare`'s record of a finished run (crate::compare::runs)
//! ```
//!
//! # Rules ([`RunDir::open`])
//! - **Create** ([`OpenMode::Create`], `train`): the folder must not hold a run (no
//!   `checkpoint.safetensors`, `config.toml` or `metrics.csv`); it is made if missing.
//! - **Resume** ([`OpenMode::Resume`], `train --resume`): the folder must hold a checkpoint, and
//!   the configuration given must equal `config.toml` in every field but `episodes`, which may
//!   grow and never shrink. Anything else (seed, algorithm, scenario, state layout, any training
//!   value) is refused with [`RunError::Changed`] naming each field, and the folder is left as it
//!   was: a folder always says how its episodes were made. After the checks, the rows of
//!   `metrics.csv` after the checkpoint (and a torn last line) are dropped; the run goes on at the
//!   checkpoint's episode, exactly as the killed run would have.
//! - **Create or resume** ([`OpenMode::CreateOrResume`], `train --resume-if-any`, `compare`,
//!   `tools/train.sh`): a folder with a checkpoint is resumed as above; a folder killed before
//!   its first checkpoint (a `config.toml` or `metrics.csv` but no checkpoint: nothing to resume)
//!   loses this module's files (the table above, down to `machines.csv`) and starts again; any
//!   other file in it is left alone; else the run is created.
//! - **One writer**: an open `RunDir` holds an exclusive lock on the folder (`flock` on the
//!   directory itself, so a refused open leaves no file behind), and a second `open` of the same
//!   folder, from any process, fails with [`RunError::Busy`] until the first ends.
//! - Every file but `metrics.csv` and `machines.csv` is written atomically (temporary file,
//!   fsync, rename); those two are appended one whole row per write, so a kill leaves at most one
//!   torn last line, which the next resume drops.
//!
//! Readers that do not train (export, eval, plot, compare's report) use [`read_config`],
//! [`read_metrics`] and [`read_checkpoint`] and take no lock.

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

use crate::checkpoint::{
    self, CheckpointError, CheckpointState, CheckpointTensors, REPLAY_DIR, RowsToSave, SegmentRef,
};
use crate::config::{ConfigError, TrainConfig};
use crate::csvio;
use crate::metrics::{self, EpisodeMetrics, MetricsError};
use crate::tensorboard::{EVENT_FILE_PREFIX, EventFileWriter, TensorBoardError};

pub use crate::checkpoint::CHECKPOINT_FILE;
pub use crate::machine::MACHINES_FILE;
pub use crate::metrics::METRICS_FILE;

/// The resolved configuration's name in a run folder.
pub const CONFIG_FILE: &str = "config.toml";

/// The one field a resume may change (upwards).
const EXTENSIBLE: &str = "episodes";

/// A run folder that cannot be opened, read or written.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RunError {
    /// The folder does not exist.
    #[error("run {path}: no such run directory")]
    NoSuchRun {
        /// The folder.
        path: String,
    },
    /// `Create` on a folder that holds a run.
    #[error(
        "run {path}: already holds a run: pass --resume to continue it, or choose another --out"
    )]
    AlreadyHoldsRun {
        /// The folder.
        path: String,
    },
    /// `Resume` on a folder without a checkpoint.
    #[error("run {path}: nothing to resume: no {CHECKPOINT_FILE}")]
    NothingToResume {
        /// The folder.
        path: String,
    },
    /// Another process (or this one) has the folder open.
    #[error(
        "run {path}: another trainer-host has this run open; wait for it or choose another --out"
    )]
    Busy {
        /// The folder.
        path: String,
    },
    /// A resume with a configuration other than the run's.
    #[error(
        "run {path}: a resume cannot change {changes}; a run keeps the configuration it was made \
         with (only --episodes may grow): start a new run with another --out"
    )]
    Changed {
        /// The folder.
        path: String,
        /// `field (run: A, given: B)` for each changed field, comma-separated.
        changes: String,
    },
    /// A resume with fewer episodes than the run's.
    #[error("run {path}: --episodes {given} is fewer than the run's {run}")]
    FewerEpisodes {
        /// The folder.
        path: String,
        /// The run's episodes.
        run: u32,
        /// The episodes given.
        given: u32,
    },
    /// `config.toml` does not parse or validate.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The checkpoint could not be read or written.
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
    /// `metrics.csv` could not be read or repaired.
    #[error(transparent)]
    Metrics(#[from] MetricsError),
    /// The event file could not be written.
    #[error(transparent)]
    TensorBoard(#[from] TensorBoardError),
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The error.
        source: std::io::Error,
    },
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> RunError + '_ {
    move |source| RunError::Io {
        path: path.display().to_string(),
        source,
    }
}

/// How [`RunDir::open`] treats what the folder holds (the module's rules).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum OpenMode {
    /// A new run; refused if the folder holds one.
    Create,
    /// Continue the run from its checkpoint; refused if there is none or the configuration
    /// differs.
    Resume,
    /// Resume if there is a checkpoint, else start (again).
    CreateOrResume,
}

/// A checkpoint read from disk: its header and its tensors.
pub type Checkpoint = (CheckpointState, CheckpointTensors);

/// An open run folder: locked, its configuration written, its metrics repaired.
#[derive(Debug)]
pub struct RunDir {
    path: PathBuf,
    resumed: Option<u32>,
    _lock: fs::File,
}

impl RunDir {
    /// Opens `path` for training `config` by `mode`'s rules. On a resume the checkpoint is
    /// returned; nothing in the folder changes unless every check passed.
    pub fn open(
        path: &Path,
        config: &TrainConfig,
        mode: OpenMode,
    ) -> Result<(Self, Option<Checkpoint>), RunError> {
        config.validate()?;
        let shown = || path.display().to_string();
        let has_checkpoint = path.join(CHECKPOINT_FILE).exists();
        match mode {
            OpenMode::Resume if !path.is_dir() => {
                return Err(RunError::NoSuchRun { path: shown() });
            }
            OpenMode::Resume if !has_checkpoint => {
                return Err(RunError::NothingToResume { path: shown() });
            }
            OpenMode::Create if holds_run(path) => {
                return Err(RunError::AlreadyHoldsRun { path: shown() });
            }
            _ => {}
        }
        fs::create_dir_all(path).map_err(io_err(path))?;
        let lock = lock(path)?;
        if has_checkpoint {
            let existing = read_config(path)?;
            check_resume(path, &existing, config)?;
            let checkpoint = read_checkpoint(path)?;
            let episodes_done = checkpoint.0.episodes_done;
            if config.episodes != existing.episodes {
                write_config(path, config)?;
            }
            metrics::repair(&path.join(METRICS_FILE), episodes_done)?;
            let run = Self::opened(path, Some(episodes_done), lock)?;
            return Ok((run, Some(checkpoint)));
        }
        if holds_run(path) {
            // Killed before its first checkpoint (`CreateOrResume` only): start it again.
            remove_run_files(path)?;
        }
        write_config(path, config)?;
        let metrics_path = path.join(METRICS_FILE);
        checkpoint::write_atomically(&metrics_path, &csvio::header::<EpisodeMetrics>())
            .map_err(io_err(&metrics_path))?;
        Ok((Self::opened(path, None, lock)?, None))
    }

    fn opened(path: &Path, resumed: Option<u32>, lock: fs::File) -> Result<Self, RunError> {
        let machines = path.join(MACHINES_FILE);
        crate::machine::record(path, resumed.unwrap_or(0)).map_err(io_err(&machines))?;
        Ok(Self {
            path: path.to_path_buf(),
            resumed,
            _lock: lock,
        })
    }

    /// The folder.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The checkpoint's episode when the run was resumed; `None` for a run that starts.
    pub fn resumed_at(&self) -> Option<u32> {
        self.resumed
    }

    /// The log new episodes go to: `metrics.csv` and the event file (rebuilt from the rows
    /// `metrics.csv` kept; `wall_before` is the training time before this start).
    pub fn metrics_log(&self, wall_before: f64) -> Result<MetricsLog, RunError> {
        let kept = match self.resumed {
            Some(_) => read_metrics(&self.path)?,
            None => Vec::new(),
        };
        let events = EventFileWriter::create(&self.path, &kept, wall_before)?;
        let path = self.path.join(METRICS_FILE);
        let file = fs::OpenOptions::new()
            .append(true)
            .open(&path)
            .map_err(io_err(&path))?;
        Ok(MetricsLog { path, file, events })
    }

    /// Writes the checkpoint (a kill leaves the old one or the new one), the replay's rows in
    /// segments beside it: only those written since the last save, whose segments are
    /// `previous`. Returns the segments it names, the next save's `previous`.
    pub fn save_checkpoint(
        &self,
        state: &CheckpointState,
        tensors: &CheckpointTensors,
        rows: &RowsToSave<'_>,
        previous: &[SegmentRef],
    ) -> Result<Vec<SegmentRef>, RunError> {
        Ok(checkpoint::save(
            &self.path.join(CHECKPOINT_FILE),
            state,
            tensors,
            rows,
            previous,
        )?)
    }
}

/// Appends finished episodes to `metrics.csv` and the event file.
pub struct MetricsLog {
    path: PathBuf,
    file: fs::File,
    events: EventFileWriter,
}

impl MetricsLog {
    /// One episode: one whole-row write to `metrics.csv`, unbuffered, so a checkpoint written
    /// after it is never ahead of its rows (a kill leaves at most one torn last line, which
    /// resume drops), then its event.
    pub fn append(&mut self, m: &EpisodeMetrics) -> Result<(), RunError> {
        self.file
            .write_all(&csvio::rows([m]))
            .map_err(io_err(&self.path))?;
        Ok(self.events.append(m)?)
    }
}

/// Whether the folder holds a run (or the start of one).
fn holds_run(path: &Path) -> bool {
    [CHECKPOINT_FILE, CONFIG_FILE, METRICS_FILE]
        .iter()
        .any(|f| path.join(f).exists())
}

/// The exclusive lock of the folder, held while the returned file lives.
fn lock(path: &Path) -> Result<fs::File, RunError> {
    let dir = fs::File::open(path).map_err(io_err(path))?;
    match dir.try_lock() {
        Ok(()) => Ok(dir),
        Err(fs::TryLockError::WouldBlock) => Err(RunError::Busy {
            path: path.display().to_string(),
        }),
        Err(fs::TryLockError::Error(e)) => Err(io_err(path)(e)),
    }
}

/// The resume rule: `given` equals the run's `existing` configuration but for more episodes.
fn check_resume(path: &Path, existing: &TrainConfig, given: &TrainConfig) -> Result<(), RunError> {
    let changes: Vec<String> = changed_fields(existing, given)
        .iter()
        .map(|c| format!("{} (run: {}, given: {})", c.field, c.from, c.to))
        .collect();
    if !changes.is_empty() {
        return Err(RunError::Changed {
            path: path.display().to_string(),
            changes: changes.join(", "),
        });
    }
    if given.episodes < existing.episodes {
        return Err(RunError::FewerEpisodes {
            path: path.display().to_string(),
            run: existing.episodes,
            given: given.episodes,
        });
    }
    Ok(())
}

/// A field in which two configurations differ, with both values as TOML writes them.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FieldChange {
    /// The field's name (`TrainConfig`'s, as in `config.toml`).
    pub field: String,
    /// Its value in the first configuration.
    pub from: String,
    /// Its value in the second.
    pub to: String,
}

/// Every field but `episodes` in which `to` differs from `from`, in the order of
/// `TrainConfig`'s TOML.
pub fn changed_fields(from: &TrainConfig, to: &TrainConfig) -> Vec<FieldChange> {
    let table = |c: &TrainConfig| toml::Table::try_from(c).expect("config serialises to a table");
    let (from, to) = (table(from), table(to));
    // A field at its default may be left out of the TOML (`scan`, `drive`): compare over both
    // tables' keys.
    let shown = |v: Option<&toml::Value>| v.map_or("(default)".to_owned(), ToString::to_string);
    let added = to.keys().filter(|k| !from.contains_key(*k));
    from.keys()
        .chain(added)
        .filter(|key| key.as_str() != EXTENSIBLE)
        .filter_map(|key| {
            let (a, b) = (from.get(key), to.get(key));
            (a != b).then(|| FieldChange {
                field: key.clone(),
                from: shown(a),
                to: shown(b),
            })
        })
        .collect()
}

fn write_config(path: &Path, config: &TrainConfig) -> Result<(), RunError> {
    let file = path.join(CONFIG_FILE);
    checkpoint::write_atomically(&file, config.to_toml().as_bytes()).map_err(io_err(&file))
}

/// Removes this module's files of a run killed before its first checkpoint.
fn remove_run_files(path: &Path) -> Result<(), RunError> {
    let entries = fs::read_dir(path).map_err(io_err(path))?;
    for entry in entries {
        let entry = entry.map_err(io_err(path))?;
        let name = entry.file_name();
        let name = name.to_string_lossy();
        let ours = [CONFIG_FILE, METRICS_FILE, MACHINES_FILE].contains(&name.as_ref())
            || name.starts_with(EVENT_FILE_PREFIX);
        if ours {
            fs::remove_file(entry.path()).map_err(io_err(&entry.path()))?;
        } else if name == REPLAY_DIR {
            // Segments of a first save killed before it committed.
            fs::remove_dir_all(entry.path()).map_err(io_err(&entry.path()))?;
        }
    }
    Ok(())
}

/// Reads a run's resolved configuration.
pub fn read_config(run: &Path) -> Result<TrainConfig, RunError> {
    if !run.is_dir() {
        return Err(RunError::NoSuchRun {
            path: run.display().to_string(),
        });
    }
    let path = run.join(CONFIG_FILE);
    let text = fs::read_to_string(&path).map_err(io_err(&path))?;
    Ok(TrainConfig::from_toml_str(
        &text,
        &path.display().to_string(),
    )?)
}

/// Reads a run's `metrics.csv`: its episodes, in order.
pub fn read_metrics(run: &Path) -> Result<Vec<EpisodeMetrics>, RunError> {
    Ok(metrics::read(&run.join(METRICS_FILE))?)
}

/// Reads a run's latest checkpoint.
pub fn read_checkpoint(run: &Path) -> Result<Checkpoint, RunError> {
    let path = run.join(CHECKPOINT_FILE);
    if !path.exists() {
        return Err(RunError::NothingToResume {
            path: run.display().to_string(),
        });
    }
    Ok(checkpoint::load(&path)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("rundir-{name}-{}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        dir
    }

    fn listing(dir: &Path) -> Vec<(String, Vec<u8>)> {
        let mut files: Vec<_> = fs::read_dir(dir)
            .unwrap()
            .map(|e| {
                let e = e.unwrap();
                (
                    e.file_name().to_string_lossy().into_owned(),
                    fs::read(e.path()).unwrap(),
                )
            })
            .collect();
        files.sort();
        files
    }

    #[test]
    fn changed_fields_name_each_change_but_episodes() {
        let run = TrainConfig::default();
        let given = TrainConfig {
            seed: 7,
            episodes: 900,
            state: policy_core::StateLayout::History,
            ..run.clone()
        };
        let change = |field: &str, from: &str, to: &str| FieldChange {
            field: field.into(),
            from: from.into(),
            to: to.into(),
        };
        assert_eq!(
            changed_fields(&run, &given),
            [
                change("seed", "1", "7"),
                change("state", "\"paper\"", "\"history\"")
            ]
        );
        assert!(changed_fields(&run, &run).is_empty());
    }

    #[test]
    fn create_refuses_a_run_and_a_second_opener_is_busy() {
        let dir = scratch("create");
        let config = TrainConfig {
            episodes: 3,
            ..TrainConfig::default()
        };
        let (run, checkpoint) = RunDir::open(&dir, &config, OpenMode::Create).unwrap();
        assert!(checkpoint.is_none() && run.resumed_at().is_none());
        assert_eq!(read_config(&dir).unwrap(), config);
        // Locked while `run` lives, by whichever mode asks.
        let e = RunDir::open(&dir, &config, OpenMode::CreateOrResume).unwrap_err();
        assert!(matches!(e, RunError::Busy { .. }), "{e}");
        drop(run);
        let before = listing(&dir);
        let e = RunDir::open(&dir, &config, OpenMode::Create).unwrap_err();
        assert!(matches!(e, RunError::AlreadyHoldsRun { .. }), "{e}");
        let e = RunDir::open(&dir, &config, OpenMode::Resume).unwrap_err();
        assert!(matches!(e, RunError::NothingToResume { .. }), "{e}");
        assert_eq!(listing(&dir), before, "a refused open changes nothing");

        // Killed before its first checkpoint: this module's files go, a user's file stays.
        fs::write(dir.join("notes.txt"), b"mine").unwrap();
        let other = TrainConfig { seed: 5, ..config };
        let (run, _) = RunDir::open(&dir, &other, OpenMode::CreateOrResume).unwrap();
        assert_eq!(read_config(&dir).unwrap(), other);
        assert_eq!(fs::read(dir.join("notes.txt")).unwrap(), b"mine");
        assert_eq!(
            crate::machine::read(&dir).len(),
            1,
            "machines.csv started again"
        );
        drop(run);
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn resume_of_a_missing_folder_is_named() {
        let dir = scratch("missing");
        let e = RunDir::open(&dir, &TrainConfig::default(), OpenMode::Resume).unwrap_err();
        assert_eq!(
            e.to_string(),
            format!("run {}: no such run directory", dir.display())
        );
        assert!(!dir.exists());
    }
}
