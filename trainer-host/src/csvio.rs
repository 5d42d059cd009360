//! CSV files as rows of one serde struct each, read and written with the `csv` crate: the one
//! schema of `metrics.csv` ([`crate::metrics::EpisodeMetrics`]), `calls.csv`, `episodes.csv` and
//! `runs.csv` and `slurm/submitted.csv` ([`crate::compare`]).
//!
//! A struct's field names (serde `rename`s: `train/reward`) are its file's header, its field
//! order the column order. Floats keep the fixed decimals the files have always had through
//! [`fixed`] and [`fixed_opt`] (`#[serde(serialize_with = "fixed::<4, _>")]`: `{:.4}`), flags are
//! `0`/`1` through [`bit`]; reading parses the same text back (`NaN` and an empty optional
//! included).

use std::path::Path;

use serde::de::DeserializeOwned;
use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// Serialises a float with `D` decimals, as `format!("{x:.D$}")` (`NaN`, `inf` as Rust prints
/// them).
pub fn fixed<const D: usize, S: Serializer>(x: &f64, s: S) -> Result<S::Ok, S::Error> {
    s.collect_str(&format_args!("{x:.D$}"))
}

/// [`fixed`] for an optional float: an empty field for `None`.
pub fn fixed_opt<const D: usize, S: Serializer>(x: &Option<f64>, s: S) -> Result<S::Ok, S::Error> {
    match x {
        Some(x) => fixed::<D, S>(x, s),
        None => s.serialize_none(),
    }
}

/// A flag as `0` / `1` (`#[serde(with = "bit")]`); reading takes any integer, non-zero is true.
pub mod bit {
    use super::{Deserialize, Deserializer, Serializer};

    /// Writes `0` or `1`.
    pub fn serialize<S: Serializer>(x: &bool, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_u8(u8::from(*x))
    }

    /// Reads an integer; non-zero is true.
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<bool, D::Error> {
        Ok(i64::deserialize(d)? != 0)
    }
}

/// The header line of `T`'s file, terminator included: its field names, in order.
pub fn header<T: Serialize + Default>() -> Vec<u8> {
    // The csv crate writes a struct's header only before its first row: write a default row
    // and keep the line before it.
    let mut writer = csv::Writer::from_writer(Vec::new());
    writer
        .serialize(T::default())
        .expect("a schema row serialises");
    let bytes = writer.into_inner().expect("writing to memory cannot fail");
    let end = bytes
        .iter()
        .position(|&b| b == b'\n')
        .map_or(bytes.len(), |i| i + 1);
    bytes[..end].to_vec()
}

/// `rows` as CSV lines, without the header.
pub fn rows<'a, T: Serialize + 'a>(rows: impl IntoIterator<Item = &'a T>) -> Vec<u8> {
    let mut writer = csv::WriterBuilder::new()
        .has_headers(false)
        .from_writer(Vec::new());
    for row in rows {
        writer.serialize(row).expect("a schema row serialises");
    }
    writer.into_inner().expect("writing to memory cannot fail")
}

/// A whole file: the header, then `rows`.
pub fn file<'a, T: Serialize + Default + 'a>(rows_: impl IntoIterator<Item = &'a T>) -> Vec<u8> {
    let mut bytes = header::<T>();
    bytes.extend(rows(rows_));
    bytes
}

/// Every row of the file at `path`, matched to `T`'s fields by the header.
pub fn read<T: DeserializeOwned>(path: &Path) -> Result<Vec<T>, csv::Error> {
    csv::Reader::from_path(path)?.deserialize().collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, Default, PartialEq, Serialize, Deserialize)]
    struct Row {
        name: String,
        #[serde(rename = "x/value", serialize_with = "fixed::<3, _>")]
        value: f64,
        #[serde(with = "bit")]
        flag: bool,
        #[serde(serialize_with = "fixed_opt::<1, _>")]
        maybe: Option<f64>,
    }

    #[test]
    fn a_row_round_trips_with_fixed_decimals_flags_and_quoting() {
        let rows = [
            Row {
                name: "a \"b\", c".into(),
                value: 1.0 / 3.0,
                flag: true,
                maybe: None,
            },
            Row {
                name: "plain".into(),
                value: f64::NAN,
                flag: false,
                maybe: Some(2.04),
            },
        ];
        let bytes = file(&rows);
        assert_eq!(
            String::from_utf8(bytes.clone()).unwrap(),
            "name,x/value,flag,maybe\n\"a \"\"b\"\", c\",0.333,1,\nplain,NaN,0,2.0\n"
        );
        let dir = std::env::temp_dir().join(format!("csvio-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("rows.csv");
        std::fs::write(&path, &bytes).unwrap();
        let back: Vec<Row> = read(&path).unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
        assert_eq!(back[0].name, rows[0].name);
        assert_eq!(back[0].value, 0.333);
        assert!(back[0].flag && back[0].maybe.is_none());
        assert!(back[1].value.is_nan() && !back[1].flag);
        assert_eq!(back[1].maybe, Some(2.0));
    }

    #[test]
    fn an_empty_file_is_its_header() {
        assert_eq!(file::<Row>([]), b"name,x/value,flag,maybe\n");
    }
}
