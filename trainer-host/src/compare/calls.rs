//! `calls.csv`: one [`CallRecord`] per `compare` call that ran to its end, appended in `--out`
//! (the report lists them and sums their wall time).

use std::io::Write as _;
use std::path::Path;

use serde::{Deserialize, Serialize};

use super::args::{CompareError, file_err};
use crate::csvio;

/// File in `--out` with one [`CallRecord`] per `compare` call that ran to its end.
pub const CALLS_FILE: &str = "calls.csv";

/// One row of `calls.csv`, the file's one schema.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct CallRecord {
    /// When the call started, UTC ([`utc_now`]).
    pub started_utc: String,
    /// Wall time of the call, seconds (one decimal).
    #[serde(serialize_with = "csvio::fixed::<1, _>")]
    pub wall_s: f64,
    /// Runs it finished.
    pub runs_finished: usize,
    /// Its command line (CSV-quoted where it needs to be).
    pub command: String,
}

/// The current time as `YYYY-MM-DDTHH:MM:SSZ`.
pub fn utc_now() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let (days, rem) = ((secs / 86_400) as i64, secs % 86_400);
    // Civil date from days since 1970-01-01 (H. Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!(
        "{year:04}-{month:02}-{day:02}T{:02}:{:02}:{:02}Z",
        rem / 3600,
        (rem / 60) % 60,
        rem % 60
    )
}

/// Appends `call` to `out/calls.csv` (with the header if the file is new), in one write.
pub fn log_call(out: &Path, call: &CallRecord) -> Result<(), CompareError> {
    let path = out.join(CALLS_FILE);
    let mut bytes = if path.exists() {
        Vec::new()
    } else {
        csvio::header::<CallRecord>()
    };
    bytes.extend(csvio::rows([call]));
    std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&path)
        .and_then(|mut f| f.write_all(&bytes))
        .map_err(|e| file_err(&path, e))
}

/// Reads `out/calls.csv` (nothing when there is none; rows that do not parse are left out).
pub fn read_calls(out: &Path) -> Vec<CallRecord> {
    let Ok(mut reader) = csv::Reader::from_path(out.join(CALLS_FILE)) else {
        return Vec::new();
    };
    reader.deserialize().filter_map(Result::ok).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn utc_now_is_an_iso_date() {
        let now = utc_now();
        assert_eq!(now.len(), 20, "{now}");
        assert!(now.starts_with("20") && now.ends_with('Z'), "{now}");
    }

    /// `calls.csv` once turned every `"` of a command into `'`: it is CSV-quoted now, and the
    /// command reads back as it was.
    #[test]
    fn calls_csv_quotes_the_command_and_reads_it_back() {
        let dir = std::env::temp_dir().join(format!("calls-csv-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let _ = std::fs::remove_file(dir.join(CALLS_FILE));
        let calls = [
            CallRecord {
                started_utc: "2026-12-14T19:47:28Z".into(),
                wall_s: 910.46,
                runs_finished: 48,
                command: "trainer-host compare --algos dqn,per-d2mqn --out runs/compare".into(),
            },
            CallRecord {
                started_utc: "2026-12-15T01:02:03Z".into(),
                wall_s: 0.04,
                runs_finished: 0,
                command: r#"trainer-host compare --scenarios "my scenario.toml" --report-only"#
                    .into(),
            },
        ];
        for call in &calls {
            log_call(&dir, call).unwrap();
        }
        let text = std::fs::read_to_string(dir.join(CALLS_FILE)).unwrap();
        assert_eq!(
            text,
            "started_utc,wall_s,runs_finished,command\n\
             2026-12-14T19:47:28Z,910.5,48,\"trainer-host compare --algos dqn,per-d2mqn --out \
             runs/compare\"\n\
             2026-12-15T01:02:03Z,0.0,0,\"trainer-host compare --scenarios \"\"my scenario.toml\
             \"\" --report-only\"\n"
        );
        let back = read_calls(&dir);
        std::fs::remove_dir_all(&dir).unwrap();
        assert_eq!(back.len(), 2);
        assert_eq!(back[1].command, calls[1].command);
        assert_eq!((back[0].wall_s, back[0].runs_finished), (910.5, 48));
    }
}
