//! TensorBoard event files in a run directory, beside `metrics.csv`: one scalar per episode for
//! each tag of [`TAGS`], at step `train/total_steps` (the run's environment steps when the episode
//! ended), named as CleanRL and Stable-Baselines3 name them. `tensorboard --logdir runs/` opens
//! them.
//!
//! Every value comes from the episode's [`EpisodeMetrics`] row as `metrics.csv` holds it (the row
//! is passed through its CSV text first), so the two files cannot disagree:
//!
//! | tag | value |
//! |---|---|
//! | `charts/episodic_return` | `train/reward` |
//! | `charts/episodic_length` | `train/steps` |
//! | `charts/goals` | `train/goals` |
//! | `charts/success` | 1 when the episode did not end in a collision (`train/collision` 0), else 0: docs/SPEC.md section 7's success |
//! | `charts/epsilon` | `train/epsilon` |
//! | `charts/beta` | `train/beta` |
//! | `losses/td_loss` | `loss/mean`; no point for an episode without updates (NaN in the CSV: before the buffer holds a batch) |
//! | `losses/abs_td` | `loss/abs_td`; idem |
//! | `charts/SPS` | environment steps per second over the episode: `train/steps / (time/wall_s - previous row's time/wall_s)` (0 for the first row); no point when the difference is 0 at the CSV's millisecond resolution |
//!
//! Values are stored as TensorBoard's `simple_value` (f32). Each event's wall time is the run's
//! start plus `time/wall_s`, so TensorBoard's "relative" axis is the training time of the CSV,
//! resumes included.
//!
//! The format is TensorFlow's TFRecord framing (length, masked CRC-32C of the length, the bytes,
//! their masked CRC-32C) around `tensorflow.Event` protobuf messages (`event.proto`,
//! `summary.proto`): a `file_version` event first, then one event per episode holding its
//! scalars. It is written here (the `crc` crate's CRC-32C) rather than with a TensorBoard crate:
//! `tboard` 0.1.1 runs `prost-build` in its build script, which needs `protoc` installed, and
//! `tensorboard-rs` 0.5.9 panics on every I/O error from a background thread, names two writers
//! of one process and second alike, and brings `image` 0.23 and end-of-life `protobuf` 2.
//!
//! Resume: the event file is a function of `metrics.csv`. [`EventFileWriter::create`] replaces
//! every event file in the run directory by one new file holding the rows `metrics.csv` kept
//! (after [`crate::metrics::repair`] dropped the rows after the checkpoint and a torn line),
//! and training appends to it. Events of episodes a kill lost from `metrics.csv`, and a torn last
//! record, go with the old file, so any reader (TensorBoard's Python reader or its Rust data
//! server, with or without purging of orphaned data) sees each episode once, with the values of
//! `metrics.csv`. A kill between a row of `metrics.csv` and its event leaves that row without its
//! event until the run is resumed.

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

use crate::checkpoint;
use crate::csvio;
use crate::metrics::EpisodeMetrics;

/// The start of every event file's name (`events.out.tfevents.SECONDS.HOST.PID`, TensorFlow's
/// convention; TensorBoard reads files whose names contain `tfevents`).
pub const EVENT_FILE_PREFIX: &str = "events.out.tfevents.";

/// The tags written for every episode, in the order of each episode's event.
pub const TAGS: [&str; 9] = [
    "charts/episodic_return",
    "charts/episodic_length",
    "charts/goals",
    "charts/success",
    "charts/epsilon",
    "charts/beta",
    "losses/td_loss",
    "losses/abs_td",
    "charts/SPS",
];

/// The version string of the first event of every file (TensorFlow's `brain.Event:2`).
const FILE_VERSION: &str = "brain.Event:2";

/// CRC-32C (Castagnoli), the checksum of TFRecord framing.
const CRC32C: crc::Crc<u32> = crc::Crc::<u32>::new(&crc::CRC_32_ISCSI);

/// Event files could not be written.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum TensorBoardError {
    /// A file or the run directory could not be read, written or removed.
    #[error("{path}: {source}")]
    Io {
        /// The file or directory.
        path: String,
        /// The error.
        source: std::io::Error,
    },
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> TensorBoardError + '_ {
    move |source| TensorBoardError::Io {
        path: path.display().to_string(),
        source,
    }
}

/// The masked CRC-32C of TFRecord framing: the CRC rotated right by 15 bits plus `0xa282ead8`.
pub fn masked_crc32c(bytes: &[u8]) -> u32 {
    let crc = CRC32C.checksum(bytes);
    (crc.rotate_right(15)).wrapping_add(0xa282_ead8)
}

/// One TFRecord: `u64` length, masked CRC-32C of those 8 bytes, `data`, masked CRC-32C of `data`
/// (all little-endian).
pub fn tf_record(data: &[u8]) -> Vec<u8> {
    let len = (data.len() as u64).to_le_bytes();
    let mut out = Vec::with_capacity(data.len() + 16);
    out.extend_from_slice(&len);
    out.extend_from_slice(&masked_crc32c(&len).to_le_bytes());
    out.extend_from_slice(data);
    out.extend_from_slice(&masked_crc32c(data).to_le_bytes());
    out
}

/// What an event carries (`Event.what`, the two cases written here).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum EventWhat<'a> {
    /// `file_version` (field 3).
    FileVersion(&'a str),
    /// `summary` (field 5): scalars as `(tag, simple_value)`.
    Scalars(&'a [(&'a str, f32)]),
}

fn put_varint(out: &mut Vec<u8>, mut v: u64) {
    while v >= 0x80 {
        out.push((v as u8) | 0x80);
        v >>= 7;
    }
    out.push(v as u8);
}

/// A protobuf field key: field number and wire type (0 varint, 1 64-bit, 2 bytes, 5 32-bit).
fn put_key(out: &mut Vec<u8>, field: u32, wire_type: u8) {
    put_varint(out, u64::from(field) << 3 | u64::from(wire_type));
}

fn put_bytes(out: &mut Vec<u8>, field: u32, bytes: &[u8]) {
    put_key(out, field, 2);
    put_varint(out, bytes.len() as u64);
    out.extend_from_slice(bytes);
}

/// A `tensorflow.Event` message: `wall_time` (field 1, seconds since the Unix epoch), `step`
/// (field 2) and `what`. As proto3 encoders do, a zero wall time or step is left out.
pub fn encode_event(wall_time: f64, step: i64, what: EventWhat<'_>) -> Vec<u8> {
    let mut out = Vec::new();
    if wall_time != 0.0 {
        put_key(&mut out, 1, 1);
        out.extend_from_slice(&wall_time.to_le_bytes());
    }
    if step != 0 {
        put_key(&mut out, 2, 0);
        put_varint(&mut out, step as u64);
    }
    match what {
        EventWhat::FileVersion(version) => put_bytes(&mut out, 3, version.as_bytes()),
        EventWhat::Scalars(scalars) => {
            // Summary { repeated Value value = 1 }, Value { string tag = 1; float simple_value = 2 }.
            let mut summary = Vec::new();
            for (tag, value) in scalars {
                let mut v = Vec::new();
                put_bytes(&mut v, 1, tag.as_bytes());
                put_key(&mut v, 2, 5);
                v.extend_from_slice(&value.to_le_bytes());
                put_bytes(&mut summary, 1, &v);
            }
            put_bytes(&mut out, 5, &summary);
        }
    }
    out
}

/// `row` as `metrics.csv` holds it: written as its CSV line and read back (decimals as the file
/// has them).
fn as_in_csv(row: &EpisodeMetrics) -> EpisodeMetrics {
    let text = csvio::file([row]);
    csv::Reader::from_reader(text.as_slice())
        .deserialize()
        .next()
        .expect("a written row is there")
        .expect("a written row reads back")
}

/// The scalars of one episode (`row` as `metrics.csv` holds it), by [`TAGS`]; `previous_wall_s`
/// is the previous row's `time/wall_s` (0 for the first episode). NaN losses and an unmeasurable
/// SPS give no point.
pub fn episode_scalars(row: &EpisodeMetrics, previous_wall_s: f64) -> Vec<(&'static str, f32)> {
    let elapsed = row.wall_s - previous_wall_s;
    let values = [
        Some(row.reward),
        Some(f64::from(row.steps)),
        Some(f64::from(row.goals)),
        Some(if row.collision { 0.0 } else { 1.0 }),
        Some(row.epsilon),
        Some(row.beta),
        (!row.loss.is_nan()).then_some(row.loss),
        (!row.abs_td.is_nan()).then_some(row.abs_td),
        (elapsed > 0.0).then(|| f64::from(row.steps) / elapsed),
    ];
    TAGS.iter()
        .zip(values)
        .filter_map(|(&tag, v)| v.map(|v| (tag, v as f32)))
        .collect()
}

/// The event file of a run directory, appended one record per episode.
#[derive(Debug)]
pub struct EventFileWriter {
    path: PathBuf,
    file: fs::File,
    /// Unix time of the run's start, training time only: this process's start less the wall time
    /// of earlier sessions.
    origin: f64,
    previous_wall_s: f64,
}

impl EventFileWriter {
    /// Replaces the event files in `run` by one holding `rows` (the rows of `metrics.csv`, in
    /// order: none for a new run) and opens it for [`append`](Self::append). `wall_before` is
    /// the training time before this session (the checkpoint's), which with the clock now places
    /// every event at the run's start plus its `time/wall_s`.
    ///
    /// The new file is written whole and renamed into place before the old ones are removed, so
    /// a kill leaves either the old files or the new one (and at worst both, until the next
    /// resume).
    pub fn create(
        run: &Path,
        rows: &[EpisodeMetrics],
        wall_before: f64,
    ) -> Result<Self, TensorBoardError> {
        let now = SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .unwrap_or_default();
        let host = fs::read_to_string("/proc/sys/kernel/hostname")
            .ok()
            .map(|h| h.trim().replace('/', "_"))
            .filter(|h| !h.is_empty())
            .unwrap_or_else(|| "localhost".into());
        let name = format!(
            "{EVENT_FILE_PREFIX}{:010}.{host}.{}",
            now.as_secs(),
            std::process::id()
        );
        let path = run.join(name);
        let old = event_files(run)?;

        let origin = now.as_secs_f64() - wall_before;
        let mut previous_wall_s = 0.0;
        let mut bytes = tf_record(&encode_event(
            origin,
            0,
            EventWhat::FileVersion(FILE_VERSION),
        ));
        for row in rows {
            bytes.extend(episode_record(origin, &mut previous_wall_s, row));
        }
        checkpoint::write_atomically(&path, &bytes).map_err(io_err(&path))?;
        for file in old.iter().filter(|f| **f != path) {
            fs::remove_file(file).map_err(io_err(file))?;
        }
        let file = fs::OpenOptions::new()
            .append(true)
            .open(&path)
            .map_err(io_err(&path))?;
        Ok(Self {
            path,
            file,
            origin,
            previous_wall_s,
        })
    }

    /// Appends the event of one finished episode (`row` as written to `metrics.csv`), in one
    /// `write`.
    pub fn append(&mut self, row: &EpisodeMetrics) -> Result<(), TensorBoardError> {
        let record = episode_record(self.origin, &mut self.previous_wall_s, row);
        self.file.write_all(&record).map_err(io_err(&self.path))
    }

    /// The file written to.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

/// The record of one episode's event at `origin + time/wall_s`, step `train/total_steps`;
/// `previous_wall_s` moves on to this row's wall time.
fn episode_record(origin: f64, previous_wall_s: &mut f64, row: &EpisodeMetrics) -> Vec<u8> {
    let row = as_in_csv(row);
    let scalars = episode_scalars(&row, *previous_wall_s);
    *previous_wall_s = row.wall_s;
    tf_record(&encode_event(
        origin + row.wall_s,
        row.total_steps as i64,
        EventWhat::Scalars(&scalars),
    ))
}

/// The event files in `run` (names starting with [`EVENT_FILE_PREFIX`], a `.tmp` one a kill left
/// included), sorted.
pub fn event_files(run: &Path) -> Result<Vec<PathBuf>, TensorBoardError> {
    let mut files = Vec::new();
    for entry in fs::read_dir(run).map_err(io_err(run))? {
        let entry = entry.map_err(io_err(run))?;
        let is_event_file = entry
            .file_name()
            .to_str()
            .is_some_and(|n| n.starts_with(EVENT_FILE_PREFIX));
        if is_event_file {
            files.push(entry.path());
        }
    }
    files.sort();
    Ok(files)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two records as TensorBoard 2.21's own Python writer writes them
    /// (`tensorboard.summary.writer.record_writer.RecordWriter` over `event_pb2.Event`):
    /// `Event(wall_time=1700000000.25, file_version="brain.Event:2")`, then
    /// `Event(wall_time=1700000001.5, step=89, summary=Summary(value=[
    /// Value(tag="charts/episodic_return", simple_value=-776.5161),
    /// Value(tag="charts/success", simple_value=0.0)]))`.
    const TENSORBOARD_GOLDEN: [u8; 123] = [
        0x18, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xa3, 0x7f, 0x4b, 0x22, 0x09, 0x00, 0x00,
        0x10, 0x40, 0xfc, 0x54, 0xd9, 0x41, 0x1a, 0x0d, 0x62, 0x72, 0x61, 0x69, 0x6e, 0x2e, 0x45,
        0x76, 0x65, 0x6e, 0x74, 0x3a, 0x32, 0x33, 0x8d, 0x2f, 0xe9, 0x43, 0x00, 0x00, 0x00, 0x00,
        0x00, 0x00, 0x00, 0xb1, 0x85, 0x25, 0xa0, 0x09, 0x00, 0x00, 0x60, 0x40, 0xfc, 0x54, 0xd9,
        0x41, 0x10, 0x59, 0x2a, 0x36, 0x0a, 0x1d, 0x0a, 0x16, 0x63, 0x68, 0x61, 0x72, 0x74, 0x73,
        0x2f, 0x65, 0x70, 0x69, 0x73, 0x6f, 0x64, 0x69, 0x63, 0x5f, 0x72, 0x65, 0x74, 0x75, 0x72,
        0x6e, 0x15, 0x08, 0x21, 0x42, 0xc4, 0x0a, 0x15, 0x0a, 0x0e, 0x63, 0x68, 0x61, 0x72, 0x74,
        0x73, 0x2f, 0x73, 0x75, 0x63, 0x63, 0x65, 0x73, 0x73, 0x15, 0x00, 0x00, 0x00, 0x00, 0xa9,
        0xec, 0xd8, 0x8a,
    ];

    #[test]
    fn records_are_tensorboards_own_bytes() {
        assert_eq!(
            CRC32C.checksum(b"123456789"),
            0xe306_9283,
            "CRC-32C check value"
        );
        let mut bytes = tf_record(&encode_event(
            1_700_000_000.25,
            0,
            EventWhat::FileVersion(FILE_VERSION),
        ));
        bytes.extend(tf_record(&encode_event(
            1_700_000_001.5,
            89,
            EventWhat::Scalars(&[
                ("charts/episodic_return", -776.5161),
                ("charts/success", 0.0),
            ]),
        )));
        assert_eq!(bytes, TENSORBOARD_GOLDEN);
    }

    /// What a test reads back of an event: wall time, step, file version or scalars.
    #[derive(Debug, PartialEq)]
    struct Decoded {
        wall_time: f64,
        step: i64,
        file_version: Option<String>,
        scalars: Vec<(String, f32)>,
    }

    fn varint(bytes: &[u8], at: &mut usize) -> u64 {
        let (mut v, mut shift) = (0u64, 0);
        loop {
            let b = bytes[*at];
            *at += 1;
            v |= u64::from(b & 0x7f) << shift;
            if b < 0x80 {
                return v;
            }
            shift += 7;
        }
    }

    /// The fields of a message as (field, wire type, payload); varints as their 8 LE bytes.
    fn fields(bytes: &[u8]) -> Vec<(u64, u64, Vec<u8>)> {
        let (mut out, mut at) = (Vec::new(), 0);
        while at < bytes.len() {
            let key = varint(bytes, &mut at);
            let payload = match key & 7 {
                0 => varint(bytes, &mut at).to_le_bytes().to_vec(),
                1 => (bytes[at..at + 8].to_vec(), at += 8).0,
                2 => {
                    let n = varint(bytes, &mut at) as usize;
                    (bytes[at..at + n].to_vec(), at += n).0
                }
                5 => (bytes[at..at + 4].to_vec(), at += 4).0,
                t => panic!("wire type {t}"),
            };
            out.push((key >> 3, key & 7, payload));
        }
        out
    }

    /// Splits a file into its records, checking both CRCs of each, and decodes each event.
    fn read_events(path: &Path) -> Vec<Decoded> {
        let bytes = fs::read(path).unwrap();
        let (mut at, mut events) = (0, Vec::new());
        while at < bytes.len() {
            let len_bytes = &bytes[at..at + 8];
            let len = u64::from_le_bytes(len_bytes.try_into().unwrap()) as usize;
            let crc = u32::from_le_bytes(bytes[at + 8..at + 12].try_into().unwrap());
            assert_eq!(crc, masked_crc32c(len_bytes), "length CRC at {at}");
            let data = &bytes[at + 12..at + 12 + len];
            let crc = u32::from_le_bytes(bytes[at + 12 + len..at + 16 + len].try_into().unwrap());
            assert_eq!(crc, masked_crc32c(data), "data CRC at {at}");
            at += 16 + len;
            let mut event = Decoded {
                wall_time: 0.0,
                step: 0,
                file_version: None,
                scalars: Vec::new(),
            };
            for (field, _, payload) in fields(data) {
                match field {
                    1 => event.wall_time = f64::from_le_bytes(payload.try_into().unwrap()),
                    2 => event.step = i64::from_le_bytes(payload.try_into().unwrap()),
                    3 => event.file_version = Some(String::from_utf8(payload).unwrap()),
                    5 => {
                        for (_, _, value) in fields(&payload) {
                            let value = fields(&value);
                            let tag = String::from_utf8(value[0].2.clone()).unwrap();
                            let x = f32::from_le_bytes(value[1].2.clone().try_into().unwrap());
                            event.scalars.push((tag, x));
                        }
                    }
                    f => panic!("unexpected field {f}"),
                }
            }
            events.push(event);
        }
        events
    }

    fn row(episode: u32, total_steps: u64, wall_s: f64) -> EpisodeMetrics {
        EpisodeMetrics {
            episode,
            steps: 40,
            total_steps,
            reward: -12.345_678,
            goals: 1,
            collision: episode == 0,
            truncated: episode != 0,
            epsilon: 0.99,
            beta: 0.4,
            loss: if episode == 0 { f64::NAN } else { 0.5 },
            abs_td: if episode == 0 { f64::NAN } else { 0.25 },
            wall_s,
        }
    }

    fn tags(event: &Decoded) -> Vec<&str> {
        event.scalars.iter().map(|(t, _)| t.as_str()).collect()
    }

    #[test]
    fn a_run_reads_back_as_its_csv_rows_and_a_resume_replaces_the_file() {
        let dir = std::env::temp_dir().join(format!("tensorboard-test-{}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        fs::create_dir_all(&dir).unwrap();
        // Episode 2 ends in the same millisecond as episode 1: no SPS point.
        let rows = [row(0, 40, 0.5), row(1, 80, 0.7504), row(2, 120, 0.7501)];

        let mut writer = EventFileWriter::create(&dir, &[], 0.0).unwrap();
        for r in &rows {
            writer.append(r).unwrap();
        }
        let first = writer.path().to_path_buf();
        drop(writer);
        let events = read_events(&first);
        assert_eq!(events.len(), 4);
        assert_eq!(events[0].file_version.as_deref(), Some(FILE_VERSION));
        let origin = events[0].wall_time;
        assert_eq!(
            events[1..].iter().map(|e| e.step).collect::<Vec<_>>(),
            [40, 80, 120]
        );
        // Relative time is the CSV's wall time (3 decimals).
        assert!((events[2].wall_time - origin - 0.75).abs() < 1e-6);
        // Episode 0: no updates, so no loss points; a collision, so no success.
        assert_eq!(
            tags(&events[1]),
            [
                "charts/episodic_return",
                "charts/episodic_length",
                "charts/goals",
                "charts/success",
                "charts/epsilon",
                "charts/beta",
                "charts/SPS"
            ]
        );
        assert_eq!(tags(&events[2]), TAGS);
        assert_eq!(tags(&events[3]), &TAGS[..8]);
        let value = |e: &Decoded, tag: &str| e.scalars.iter().find(|(t, _)| t == tag).unwrap().1;
        assert_eq!(value(&events[1], "charts/episodic_return"), -12.3457);
        assert_eq!(value(&events[1], "charts/success"), 0.0);
        assert_eq!(value(&events[2], "charts/success"), 1.0);
        assert_eq!(value(&events[1], "charts/SPS"), 80.0);
        assert_eq!(
            value(&events[2], "charts/SPS"),
            (40.0 / (0.750 - 0.5)) as f32
        );
        assert_eq!(value(&events[2], "losses/td_loss"), 0.5);

        // A resume at episode 2: a stale file and a torn temporary one go, the rows stay.
        let stale = dir.join(format!("{EVENT_FILE_PREFIX}0000000001.old.1"));
        fs::write(&stale, b"torn").unwrap();
        fs::write(
            dir.join(format!("{EVENT_FILE_PREFIX}0000000002.old.1.tmp")),
            b"",
        )
        .unwrap();
        let writer = EventFileWriter::create(&dir, &rows[..2], 0.7504).unwrap();
        assert_eq!(event_files(&dir).unwrap(), [writer.path().to_path_buf()]);
        let resumed = read_events(writer.path());
        assert_eq!(resumed.len(), 3);
        for (a, b) in resumed[1..].iter().zip(&events[1..3]) {
            assert_eq!((a.step, &a.scalars), (b.step, &b.scalars));
        }
        fs::remove_dir_all(&dir).unwrap();
    }
}
