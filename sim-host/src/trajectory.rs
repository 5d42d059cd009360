//! The trajectory CSV (format: the crate README, section "Trajectory CSV"): one schema,
//! [`TrajectoryRow`], written by [`TrajectoryWriter`] (`trainer-host eval`, `sim-host robot`) and
//! read by [`read_trajectory`] (`sim-host render`).

use std::collections::BTreeMap;
use std::io::Write;
use std::path::Path;

use serde::{Deserialize, Serialize, Serializer};

use crate::env::{Observation, Step};
use crate::rollout::Event;

/// Header of the trajectory CSV ([`TrajectoryRow`]'s fields, in order).
pub const TRAJECTORY_HEADER: &str =
    "episode,step,x,y,yaw,goal_x,goal_y,reward,terminated,truncated,goal_reached";

/// Columns a file must have to be drawn.
const REQUIRED: [&str; 5] = ["episode", "step", "x", "y", "yaw"];

/// One row: the robot after one step (or after the reset, step 0).
///
/// f32 values are written with Rust's shortest round-trip `Display` (no exponent, `0` not
/// `0.0`), so they read back bit for bit; booleans as 0/1. Reading, only
/// [`REQUIRED`](TRAJECTORY_HEADER) columns must be present (in any order); the others default.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrajectoryRow {
    /// Episode number; the rows of one episode form one path.
    pub episode: u64,
    /// Step index within the episode (`info.step`; 0 for the reset observation).
    pub step: u64,
    /// Robot x after the step (m).
    #[serde(serialize_with = "display")]
    pub x: f32,
    /// Robot y after the step (m).
    #[serde(serialize_with = "display")]
    pub y: f32,
    /// Robot heading after the step (rad).
    #[serde(serialize_with = "display")]
    pub yaw: f32,
    /// The goal in that step's observation (m), when known.
    #[serde(default, serialize_with = "display_opt")]
    pub goal_x: Option<f32>,
    /// See `goal_x`.
    #[serde(default, serialize_with = "display_opt")]
    pub goal_y: Option<f32>,
    /// The step's reward (0 for the reset observation).
    #[serde(default, serialize_with = "display")]
    pub reward: f32,
    /// The step ended the episode by a terminal event (0/1).
    #[serde(default)]
    pub terminated: u8,
    /// The step ended the episode by the step limit (0/1).
    #[serde(default)]
    pub truncated: u8,
    /// The step reached the goal (0/1).
    #[serde(default)]
    pub goal_reached: u8,
}

fn display<S: Serializer>(v: &f32, s: S) -> Result<S::Ok, S::Error> {
    s.collect_str(v)
}

fn display_opt<S: Serializer>(v: &Option<f32>, s: S) -> Result<S::Ok, S::Error> {
    match v {
        Some(v) => s.collect_str(v),
        None => s.serialize_str(""),
    }
}

impl TrajectoryRow {
    /// The row of an episode's reset observation: step 0, reward 0.
    pub fn start(episode: u64, obs: &Observation) -> Self {
        Self {
            episode,
            step: 0,
            x: obs.pose.x,
            y: obs.pose.y,
            yaw: obs.pose.yaw,
            goal_x: Some(obs.goal.0),
            goal_y: Some(obs.goal.1),
            reward: 0.0,
            terminated: 0,
            truncated: 0,
            goal_reached: 0,
        }
    }

    /// The row of one step; `step` column = `step.info.step` (1 after the first step).
    pub fn after(episode: u64, step: &Step) -> Self {
        Self {
            step: u64::from(step.info.step),
            reward: step.reward,
            terminated: u8::from(step.terminated),
            truncated: u8::from(step.truncated),
            goal_reached: u8::from(step.info.goal_reached),
            ..Self::start(episode, &step.obs)
        }
    }

    /// The row of a rollout event.
    pub fn of(episode: u64, event: Event<'_>) -> Self {
        match event {
            Event::Reset(obs) => Self::start(episode, obs),
            Event::Step(step) => Self::after(episode, step),
        }
    }
}

/// Why a trajectory could not be written or read.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum TrajectoryError {
    /// The file could not be opened, read or written.
    #[error("trajectory file: {0}")]
    Io(#[from] std::io::Error),
    /// The CSV is malformed.
    #[error("trajectory CSV line {line}: {message}")]
    Format {
        /// 1-based line.
        line: u64,
        /// What is wrong.
        message: String,
    },
    /// The CSV writer failed.
    #[error("trajectory CSV: {0}")]
    Csv(String),
}

/// Writes trajectory rows (header first) to any writer.
pub struct TrajectoryWriter<W: Write> {
    csv: csv::Writer<W>,
}

impl TrajectoryWriter<std::io::BufWriter<std::fs::File>> {
    /// Creates (truncates) the file at `path`.
    pub fn create(path: &Path) -> Result<Self, TrajectoryError> {
        Ok(Self::new(std::io::BufWriter::new(std::fs::File::create(
            path,
        )?)))
    }
}

impl<W: Write> TrajectoryWriter<W> {
    /// A writer onto `out`; the header goes out with the first row.
    pub fn new(out: W) -> Self {
        Self {
            csv: csv::Writer::from_writer(out),
        }
    }

    /// Writes one row.
    pub fn write(&mut self, row: &TrajectoryRow) -> Result<(), TrajectoryError> {
        self.csv.serialize(row).map_err(csv_error)
    }

    /// Writes the row of a rollout event of episode `episode`.
    pub fn record(&mut self, episode: u32, event: Event<'_>) -> Result<(), TrajectoryError> {
        self.write(&TrajectoryRow::of(u64::from(episode), event))
    }

    /// Flushes and gives back the writer.
    pub fn finish(self) -> Result<W, TrajectoryError> {
        self.csv
            .into_inner()
            .map_err(|e| TrajectoryError::Io(e.into_error()))
    }
}

fn csv_error(e: csv::Error) -> TrajectoryError {
    match e.into_kind() {
        csv::ErrorKind::Io(e) => TrajectoryError::Io(e),
        other => TrajectoryError::Csv(format!("{other:?}")),
    }
}

/// One point of a path as `sim-host render` draws it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrajectoryPoint {
    /// Step index within the episode.
    pub step: u64,
    /// Robot x (m).
    pub x: f32,
    /// Robot y (m).
    pub y: f32,
    /// Robot yaw (rad).
    pub yaw: f32,
    /// The goal at that step (m), when the file has `goal_x`, `goal_y`.
    pub goal: Option<(f32, f32)>,
}

/// A trajectory CSV: the points of each episode, in file order, keyed by episode number.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Trajectory {
    /// Episode number -> its points.
    pub episodes: BTreeMap<u64, Vec<TrajectoryPoint>>,
}

/// Parses trajectory CSV text (a header with at least `episode,step,x,y,yaw`, any order; other
/// columns optional).
pub fn parse_trajectory(text: &str) -> Result<Trajectory, TrajectoryError> {
    let mut reader = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .from_reader(text.as_bytes());
    let names: Vec<String> = match reader.headers() {
        Ok(h) => h.iter().map(str::to_owned).collect(),
        Err(e) => return Err(format_error(e, &[])),
    };
    for need in REQUIRED {
        if !names.iter().any(|n| n == need) {
            return Err(TrajectoryError::Format {
                line: 1,
                message: format!(
                    "header has no `{need}` column (need {})",
                    REQUIRED.join(",")
                ),
            });
        }
    }
    let mut traj = Trajectory::default();
    for row in reader.deserialize::<TrajectoryRow>() {
        let row = row.map_err(|e| format_error(e, &names))?;
        traj.episodes
            .entry(row.episode)
            .or_default()
            .push(TrajectoryPoint {
                step: row.step,
                x: row.x,
                y: row.y,
                yaw: row.yaw,
                goal: row.goal_x.zip(row.goal_y),
            });
    }
    Ok(traj)
}

/// A csv error as "line N: column `name`: what".
fn format_error(e: csv::Error, names: &[String]) -> TrajectoryError {
    let line = e.position().map_or(1, csv::Position::line);
    let message = match e.kind() {
        csv::ErrorKind::Deserialize { err, .. } => {
            let column = err
                .field()
                .and_then(|i| names.get(i as usize))
                .map_or(String::new(), |n| format!("column `{n}`: "));
            format!("{column}{}", err.kind())
        }
        csv::ErrorKind::UnequalLengths {
            expected_len, len, ..
        } => format!("{len} fields, header has {expected_len}"),
        other => format!("{other:?}"),
    };
    TrajectoryError::Format { line, message }
}

/// Reads a trajectory CSV file.
pub fn read_trajectory(path: &Path) -> Result<Trajectory, TrajectoryError> {
    parse_trajectory(&std::fs::read_to_string(path)?)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rollout::{Command, run_episode};
    use crate::{Env, EnvParams, Scenario};

    #[test]
    fn columns_are_read_by_name() {
        let t = parse_trajectory(
            "step,episode,x,y,yaw,goal_x,goal_y,reward\n0,3,0.0,0.0,0.0,0.6,0.0,1.5\n\
             1,3,0.03,0.0,0.1,0.6,0.0,1.4\n0,4,0,0,0,1,1,0\n",
        )
        .unwrap();
        assert_eq!(t.episodes.len(), 2);
        let e3 = &t.episodes[&3];
        assert_eq!(e3.len(), 2);
        assert_eq!(e3[1].step, 1);
        assert_eq!(e3[1].x, 0.03);
        assert_eq!(e3[1].goal, Some((0.6, 0.0)));
        assert_eq!(t.episodes[&4][0].goal, Some((1.0, 1.0)));
        let bare = parse_trajectory("episode,step,x,y,yaw\n0,0,1,2,3\n").unwrap();
        assert_eq!(bare.episodes[&0][0].goal, None);
    }

    /// The bytes the `format!` writer of earlier versions produced: header, then
    /// `{episode},{step},{x},{y},{yaw},{gx},{gy},{reward},{0/1},{0/1},{0/1}` with f32 `Display`.
    #[test]
    fn rows_are_written_byte_for_byte() {
        let row = TrajectoryRow {
            episode: 2,
            step: 17,
            x: -0.5,
            y: 1.0,
            yaw: 2.7182817,
            goal_x: Some(0.6),
            goal_y: Some(-1.2e-7),
            reward: -1000.0,
            terminated: 1,
            truncated: 0,
            goal_reached: 0,
        };
        let mut w = TrajectoryWriter::new(Vec::new());
        w.write(&row).unwrap();
        let text = String::from_utf8(w.finish().unwrap()).unwrap();
        assert_eq!(
            text,
            format!("{TRAJECTORY_HEADER}\n2,17,-0.5,1,2.7182817,0.6,-0.00000012,-1000,1,0,0\n")
        );
    }

    #[test]
    fn a_rollout_reads_back_bit_for_bit() {
        let mut env = Env::new(Scenario::builtin("dynamic").unwrap(), EnvParams::default());
        let mut w = TrajectoryWriter::new(Vec::new());
        let mut poses = Vec::new();
        let mut steps = 0;
        run_episode(
            &mut env,
            4,
            4,
            |_| {
                steps += 1;
                Ok::<_, TrajectoryError>(Command::Action(if steps > 20 { 4 } else { 3 }))
            },
            |event| {
                poses.push(match event {
                    Event::Reset(o) => o.pose,
                    Event::Step(s) => s.obs.pose,
                });
                w.record(4, event)
            },
        )
        .unwrap();
        let text = String::from_utf8(w.finish().unwrap()).unwrap();
        let t = parse_trajectory(&text).unwrap();
        let pts = &t.episodes[&4];
        assert_eq!(pts.len(), poses.len());
        for (k, (pt, pose)) in pts.iter().zip(&poses).enumerate() {
            assert_eq!(pt.step, k as u64);
            assert_eq!((pt.x, pt.y, pt.yaw), (pose.x, pose.y, pose.yaw));
        }
    }

    #[test]
    fn errors_name_line_and_column() {
        let e = parse_trajectory("episode,step,x,y\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("`yaw`"), "{e}");
        let e = parse_trajectory("episode,step,x,y,yaw\n0,0,0,0,0\n0,1,abc,0,0\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 3") && e.contains("`x`"), "{e}");
        let e = parse_trajectory("episode,step,x,y,yaw\n0,0,0,0\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 2"), "{e}");
        let e = parse_trajectory("episode,step,x,y,yaw\n-1,0,0,0,0\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("`episode`"), "{e}");
    }
}
