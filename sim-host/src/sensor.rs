//! The LIDAR and the drive as a real TurtleBot3 has them, as options (docs/SPEC.md section 22).
//! Every default is the paper's perfect robot, so no paper figure changes.
//!
//! - [`ScanModel`]: `beams` evenly spaced beams a turn from `angle_offset`, each cast to
//!   `range_max`, with Gaussian noise of sd `max(noise_sd, noise_rel * range)`, returns closer than
//!   `range_min` or farther than `range_max` and a share `invalid_rate` of the rest reported as
//!   `invalid_value` (0.0, NaN, inf or range_max); the 24 state ranges are then made by
//!   `policy_core::scan::pool_sectors`, the robot's own function. `beams = 0` (default) is the
//!   paper's 24 exact rays, not pooled.
//! - [`DriveModel`]: commands applied `command_latency` periods late, each wheel's speed off by a
//!   relative Gaussian error (`wheel_noise`), and the pose the robot senses of itself (odometry)
//!   drifting by `odom_noise_trans` per metre and `odom_noise_rot` per radian.
//!
//! Presets ([`ScanModel::preset`]): `paper`, `lds01`, `lds02`; their numbers and sources are on
//! [`ScanModel::LDS01`] and [`ScanModel::LDS02`].

use core::f64::consts::TAU;

use policy_core::state::N_RAYS;
use rand::RngExt;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

/// How a beam without a usable return is reported.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum InvalidReturn {
    /// The range limit (the paper simulator's "no hit"). Default.
    #[default]
    RangeMax,
    /// 0.0: ROBOTIS `hls_lfcd_lds_driver` (LDS-01).
    Zero,
    /// NaN: ROBOTIS `ld08_driver` leaves empty bins NaN (LDS-02).
    Nan,
    /// +inf: REP-117's "no return within range".
    Inf,
}

impl InvalidReturn {
    /// The value written into a beam, for a sensor whose far limit is `range_max`.
    pub fn value(self, range_max: f32) -> f32 {
        match self {
            Self::RangeMax => range_max,
            Self::Zero => 0.0,
            Self::Nan => f32::NAN,
            Self::Inf => f32::INFINITY,
        }
    }
}

/// The LIDAR: its beams, their noise and their faults (module docs). Deserialises from a preset
/// name (`"lds02"`) or a table of fields (missing ones take the defaults below).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields, try_from = "ScanSpec")]
pub struct ScanModel {
    /// Beams a turn, evenly spaced counter-clockwise; 0: the paper's 24 exact rays, not pooled,
    /// with `noise_sd` their only noise (docs/SPEC.md section 1). Default 0.
    pub beams: u32,
    /// Direction of beam 0 from the heading (rad, counter-clockwise). Default 0.
    pub angle_offset: f32,
    /// Returns closer than this (m) are invalid (the sensor's blind zone). Default 0 (none).
    pub range_min: f32,
    /// Beams are cast this far (m); nothing hit within it is an invalid return. Default 3.5: the
    /// LDS-01's limit, docs/SPEC.md section 1. The state still clips at its own 3.5 m.
    pub range_max: f32,
    /// Range noise floor: sd (m) of the Gaussian noise of a return. Default 0.01: the Gazebo
    /// TurtleBot3 LIDAR model, docs/SPEC.md sections 1 and 9. 0 turns it off.
    pub noise_sd: f32,
    /// Range noise proportional to the range: the sd is `max(noise_sd, noise_rel * range)`.
    /// Default 0.
    pub noise_rel: f32,
    /// Share of the returns reported invalid at random (dark, shiny or grazing surfaces). Default
    /// 0.
    pub invalid_rate: f32,
    /// How an invalid return is reported. Default `range-max`.
    pub invalid_value: InvalidReturn,
}

impl Default for ScanModel {
    fn default() -> Self {
        Self::PAPER
    }
}

/// Smallest range reported for a hit. A ray that starts inside a shape has time of impact 0,
/// which the range cleaning rule would read as "no return"; it is reported as this instead, and
/// cleaned up to `range_min` (closer than the sensor can see).
pub const MIN_HIT: f32 = 1e-4;
/// A pair of independent standard normal draws (Marsaglia's polar method).
pub fn gaussian_pair(rng: &mut impl rand::Rng) -> (f32, f32) {
    loop {
        let u: f32 = rng.random::<f32>() * 2.0 - 1.0;
        let v: f32 = rng.random::<f32>() * 2.0 - 1.0;
        let s = u * u + v * v;
        if s > 0.0 && s < 1.0 {
            let k = (-2.0 * s.ln() / s).sqrt();
            return (u * k, v * k);
        }
    }
}

/// The names of the presets, in [`ScanModel::preset`]'s order.
pub const SCAN_PRESETS: [&str; 3] = ["paper", "lds01", "lds02"];

impl ScanModel {
    /// The paper's sensor: 24 exact rays (docs/SPEC.md section 1).
    pub const PAPER: Self = Self {
        beams: 0,
        angle_offset: 0.0,
        range_min: 0.0,
        range_max: 3.5,
        noise_sd: 0.01,
        noise_rel: 0.0,
        invalid_rate: 0.0,
        invalid_value: InvalidReturn::RangeMax,
    };

    /// The LDS-01 (HLS-LFCD2), the TurtleBot3's sensor until 2022. 360 beams at 1 degree and
    /// 0.12-3.5 m (docs/SPEC.md section 9); noise: the ROBOTIS e-manual's accuracy, +-15 mm to
    /// 0.5 m and +-5 % beyond, taken as one sd (a harsher reading than a bound); invalid returns
    /// as 0.0 (`hls_lfcd_lds_driver`); the 1 % invalid rate has no datasheet figure: our
    /// assumption, which the robustness figure sweeps.
    pub const LDS01: Self = Self {
        beams: 360,
        angle_offset: 0.0,
        range_min: 0.12,
        range_max: 3.5,
        noise_sd: 0.015,
        noise_rel: 0.05,
        invalid_rate: 0.01,
        invalid_value: InvalidReturn::Zero,
    };

    /// The LDS-02 (LD08), the TurtleBot3's sensor since 2022. 460 beams (2.3 kHz fixed sampling
    /// at 5 Hz), 0.16-8 m, +-10 mm to 0.3 m and +-3 % beyond (ROBOTIS e-manual, taken as one
    /// sd), empty bins NaN (`ld08_driver`); all docs/SPEC.md section 9. The count moving with the
    /// motor speed is not modelled (a fixed 460). The 2 % invalid rate has no datasheet figure:
    /// our assumption, swept by the robustness figure.
    pub const LDS02: Self = Self {
        beams: 460,
        angle_offset: 0.0,
        range_min: 0.16,
        range_max: 8.0,
        noise_sd: 0.01,
        noise_rel: 0.03,
        invalid_rate: 0.02,
        invalid_value: InvalidReturn::Nan,
    };

    /// The preset called `name` ([`SCAN_PRESETS`]).
    pub fn preset(name: &str) -> Option<Self> {
        match name {
            "paper" => Some(Self::PAPER),
            "lds01" => Some(Self::LDS01),
            "lds02" => Some(Self::LDS02),
            _ => None,
        }
    }

    /// A command-line value: a preset name, or a TOML inline table of fields
    /// (`{ beams = 360, invalid_rate = 0.05 }`, the rest the paper's).
    pub fn parse_arg(text: &str) -> Result<Self, String> {
        parse_inline(text.trim())
    }

    /// Whether this is the paper's sensor (what a run's `config.toml` then leaves out).
    pub fn is_paper(&self) -> bool {
        *self == Self::PAPER
    }

    /// The paper's 24 rays as sensed, in place: Gaussian noise of sd `noise_sd` on each ray that
    /// `hits`, drawn two rays a draw by the polar method in ray order (the draws every committed
    /// result was made with), never below [`MIN_HIT`] (a non-positive range reads as no return).
    pub fn sense_rays(
        &self,
        ranges: &mut [f32; N_RAYS],
        hits: &[bool; N_RAYS],
        rng: &mut impl rand::Rng,
    ) {
        if self.noise_sd <= 0.0 {
            return;
        }
        for i in (0..N_RAYS).step_by(2) {
            let (a, b) = gaussian_pair(rng);
            if hits[i] {
                ranges[i] = (ranges[i] + self.noise_sd * a).max(MIN_HIT);
            }
            if i + 1 < N_RAYS && hits[i + 1] {
                ranges[i + 1] = (ranges[i + 1] + self.noise_sd * b).max(MIN_HIT);
            }
        }
    }

    /// A real sensor's beams as it reports them, in place: a beam that `hits` gets noise of sd
    /// `max(noise_sd, noise_rel * range)`, then is dropped at `invalid_rate`, and is invalid
    /// (`invalid_value`) outside `[range_min, range_max)`; a beam that missed is invalid.
    pub fn sense_beams(&self, beams: &mut [f32], hits: &[bool], rng: &mut impl rand::Rng) {
        let invalid = self.invalid_value.value(self.range_max);
        let noisy = self.noise_sd > 0.0 || self.noise_rel > 0.0;
        for (beam, &hit) in beams.iter_mut().zip(hits) {
            if !hit {
                *beam = invalid;
                continue;
            }
            let r = *beam;
            let r = if noisy {
                // Ziggurat (rand_distr): a third of the polar method's cost per beam.
                let g: f32 = rng.sample(StandardNormal);
                (r + self.noise_sd.max(self.noise_rel * r) * g).max(MIN_HIT)
            } else {
                r
            };
            let dropped = self.invalid_rate > 0.0 && rng.random::<f32>() < self.invalid_rate;
            *beam = if dropped || r < self.range_min || r >= self.range_max {
                invalid
            } else {
                r
            };
        }
    }

    /// Whether this is the paper's 24 exact rays (no beams, no pooling).
    pub fn is_paper_rays(&self) -> bool {
        self.beams == 0
    }

    /// Angle between two beams (rad).
    pub fn angle_increment(&self) -> f32 {
        (TAU / self.beams.max(1) as f64) as f32
    }

    /// Checks every field; the message names the field and the rule.
    pub fn validate(&self) -> Result<(), String> {
        let rule = |ok: bool, field: &str, value: f32, rule: &str| {
            if ok {
                Ok(())
            } else {
                Err(format!("scan.{field} = {value}: must be {rule}"))
            }
        };
        if self.beams != 0 && !(24..=MAX_BEAMS).contains(&self.beams) {
            return Err(format!(
                "scan.beams = {}: must be 0 (the paper's 24 rays) or 24..={MAX_BEAMS} (fewer \
                 than 24 leave a state sector without a beam)",
                self.beams
            ));
        }
        rule(
            self.angle_offset.is_finite(),
            "angle_offset",
            self.angle_offset,
            "finite",
        )?;
        rule(
            self.range_max.is_finite() && self.range_max > 0.0,
            "range_max",
            self.range_max,
            "finite and > 0",
        )?;
        rule(
            self.range_min >= 0.0 && self.range_min < self.range_max,
            "range_min",
            self.range_min,
            "in [0, range_max)",
        )?;
        rule(
            self.noise_sd.is_finite() && self.noise_sd >= 0.0,
            "noise_sd",
            self.noise_sd,
            "finite and >= 0",
        )?;
        rule(
            self.noise_rel.is_finite() && (0.0..=1.0).contains(&self.noise_rel),
            "noise_rel",
            self.noise_rel,
            "in [0, 1]",
        )?;
        rule(
            (0.0..=1.0).contains(&self.invalid_rate),
            "invalid_rate",
            self.invalid_rate,
            "in [0, 1]",
        )?;
        // The paper's rays take `noise_sd` and `range_max` only; a field they would ignore is
        // refused, not dropped in silence.
        let paper_rule = |value: f32, field: &str| {
            rule(
                !self.is_paper_rays() || value == 0.0,
                field,
                value,
                "0 with beams = 0 (the paper's 24 rays take noise_sd and range_max only; give \
                 beams for a real sensor)",
            )
        };
        paper_rule(self.noise_rel, "noise_rel")?;
        paper_rule(self.invalid_rate, "invalid_rate")?;
        paper_rule(self.angle_offset, "angle_offset")?;
        paper_rule(self.range_min, "range_min")?;
        if self.is_paper_rays() && self.invalid_value != InvalidReturn::RangeMax {
            return Err(format!(
                "scan.invalid_value = {:?}: must be range-max with beams = 0 (the paper's rays \
                 read range_max where nothing is hit)",
                self.invalid_value
            ));
        }
        Ok(())
    }
}

/// Most beams a scan may have (ten times the LDS-02's).
pub const MAX_BEAMS: u32 = 4600;

/// What a scan model is written as: a preset name or a table. Not `#[serde(untagged)]`, whose
/// one error ("did not match any variant") would hide which field was wrong.
enum ScanSpec {
    Preset(String),
    Fields(ScanFields),
}

impl<'de> Deserialize<'de> for ScanSpec {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct Spec;
        impl<'de> serde::de::Visitor<'de> for Spec {
            type Value = ScanSpec;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                write!(
                    f,
                    "a scan preset name ({}) or a table of scan fields",
                    SCAN_PRESETS.join(", ")
                )
            }
            fn visit_str<E: serde::de::Error>(self, name: &str) -> Result<ScanSpec, E> {
                Ok(ScanSpec::Preset(name.to_owned()))
            }
            fn visit_map<A: serde::de::MapAccess<'de>>(self, map: A) -> Result<ScanSpec, A::Error> {
                ScanFields::deserialize(serde::de::value::MapAccessDeserializer::new(map))
                    .map(ScanSpec::Fields)
            }
        }
        d.deserialize_any(Spec)
    }
}

/// [`ScanModel`]'s fields, for the table form (serde cannot use `try_from` and derive on one type).
#[derive(Deserialize)]
#[serde(default, deny_unknown_fields)]
struct ScanFields {
    beams: u32,
    angle_offset: f32,
    range_min: f32,
    range_max: f32,
    noise_sd: f32,
    noise_rel: f32,
    invalid_rate: f32,
    invalid_value: InvalidReturn,
}

impl Default for ScanFields {
    fn default() -> Self {
        let p = ScanModel::PAPER;
        Self {
            beams: p.beams,
            angle_offset: p.angle_offset,
            range_min: p.range_min,
            range_max: p.range_max,
            noise_sd: p.noise_sd,
            noise_rel: p.noise_rel,
            invalid_rate: p.invalid_rate,
            invalid_value: p.invalid_value,
        }
    }
}

impl TryFrom<ScanSpec> for ScanModel {
    type Error = String;

    fn try_from(spec: ScanSpec) -> Result<Self, String> {
        let model = match spec {
            ScanSpec::Preset(name) => Self::preset(&name).ok_or_else(|| {
                format!(
                    "unknown scan preset {name:?}: expected one of {}",
                    SCAN_PRESETS.join(", ")
                )
            })?,
            ScanSpec::Fields(f) => Self {
                beams: f.beams,
                angle_offset: f.angle_offset,
                range_min: f.range_min,
                range_max: f.range_max,
                noise_sd: f.noise_sd,
                noise_rel: f.noise_rel,
                invalid_rate: f.invalid_rate,
                invalid_value: f.invalid_value,
            },
        };
        model.validate()?;
        Ok(model)
    }
}

/// Most periods a command may wait before it is applied.
pub const MAX_COMMAND_LATENCY: u32 = 4;

/// The drive and odometry (module docs). All off by default.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DriveModel {
    /// Control periods between choosing a command and the wheels following it; until then the
    /// previous command holds (a stop at the start of an episode). Default 0. At most
    /// [`MAX_COMMAND_LATENCY`].
    pub command_latency: u32,
    /// Relative sd of each wheel's speed error, drawn every period: a wheel told `w` turns at
    /// `w (1 + wheel_noise * n)`. Default 0.
    pub wheel_noise: f32,
    /// Odometry's distance error: sd (m) per metre travelled, drawn every period. Default 0.
    pub odom_noise_trans: f32,
    /// Odometry's heading error: sd (rad) per radian turned, drawn every period. Default 0.
    pub odom_noise_rot: f32,
}

impl DriveModel {
    /// A command-line value: a TOML inline table of fields (`{ command_latency = 1 }`), or `none`.
    pub fn parse_arg(text: &str) -> Result<Self, String> {
        match text.trim() {
            "none" => Ok(Self::default()),
            t => {
                let model: Self = parse_inline(t)?;
                model.validate()?;
                Ok(model)
            }
        }
    }

    /// Whether every option is off (what a run's `config.toml` then leaves out).
    pub fn is_off(&self) -> bool {
        *self == Self::default()
    }

    /// Whether odometry drifts (else the robot senses its true pose).
    pub fn odometry_drifts(&self) -> bool {
        self.odom_noise_trans > 0.0 || self.odom_noise_rot > 0.0
    }

    /// Checks every field; the message names the field and the rule.
    pub fn validate(&self) -> Result<(), String> {
        if self.command_latency > MAX_COMMAND_LATENCY {
            return Err(format!(
                "drive.command_latency = {}: must be at most {MAX_COMMAND_LATENCY} periods",
                self.command_latency
            ));
        }
        for (field, value) in [
            ("wheel_noise", self.wheel_noise),
            ("odom_noise_trans", self.odom_noise_trans),
            ("odom_noise_rot", self.odom_noise_rot),
        ] {
            if !(value.is_finite() && (0.0..=1.0).contains(&value)) {
                return Err(format!("drive.{field} = {value}: must be in [0, 1]"));
            }
        }
        Ok(())
    }
}

/// A value written as TOML (`"lds02"` may be written without quotes), on one line.
fn parse_inline<T: serde::de::DeserializeOwned>(text: &str) -> Result<T, String> {
    #[derive(Deserialize)]
    struct Wrapper<T> {
        v: T,
    }
    let quoted = if text.starts_with('{') || text.starts_with('"') {
        text.to_owned()
    } else {
        format!("{text:?}")
    };
    toml::from_str::<Wrapper<T>>(&format!("v = {quoted}"))
        .map(|w| w.v)
        .map_err(|e| e.message().to_owned())
}

/// Unit direction of each beam of `model` in the robot frame, computed in f64.
pub fn beam_directions(model: &ScanModel) -> Vec<[f32; 2]> {
    let inc = TAU / model.beams as f64;
    (0..model.beams)
        .map(|k| {
            let a = model.angle_offset as f64 + k as f64 * inc;
            [a.cos() as f32, a.sin() as f32]
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_parse_by_name_and_tables_take_defaults() {
        let m: ScanModel = serde_json::from_str("\"lds02\"").unwrap();
        assert_eq!(m, ScanModel::LDS02);
        let m: ScanModel =
            serde_json::from_str(r#"{"beams": 360, "invalid_value": "nan"}"#).unwrap();
        assert_eq!(
            m,
            ScanModel {
                beams: 360,
                invalid_value: InvalidReturn::Nan,
                ..ScanModel::PAPER
            }
        );
        for name in SCAN_PRESETS {
            let m = ScanModel::preset(name).unwrap();
            m.validate().unwrap();
            // Round trip through the table form.
            let back: ScanModel =
                serde_json::from_str(&serde_json::to_string(&m).unwrap()).unwrap();
            assert_eq!(back, m);
        }
    }

    #[test]
    fn command_line_values_take_names_and_inline_tables() {
        assert_eq!(ScanModel::parse_arg("lds01").unwrap(), ScanModel::LDS01);
        let m = ScanModel::parse_arg("{ beams = 360, invalid_value = \"zero\" }").unwrap();
        assert_eq!((m.beams, m.invalid_value), (360, InvalidReturn::Zero));
        assert!(
            ScanModel::parse_arg("{ beams = 3 }")
                .unwrap_err()
                .contains("scan.beams")
        );
        assert!(
            ScanModel::parse_arg("lidar9")
                .unwrap_err()
                .contains("unknown scan preset")
        );
        let d = DriveModel::parse_arg("{ command_latency = 1, wheel_noise = 0.05 }").unwrap();
        assert_eq!((d.command_latency, d.wheel_noise), (1, 0.05));
        assert!(DriveModel::parse_arg("none").unwrap().is_off());
        assert!(
            DriveModel::parse_arg("{ latency = 1 }")
                .unwrap_err()
                .contains("latency")
        );
    }

    #[test]
    fn bad_scan_values_are_refused_by_name() {
        let err = serde_json::from_str::<ScanModel>("\"lds03\"").unwrap_err();
        assert!(err.to_string().contains("lds01"), "{err}");
        for (json, field) in [
            (r#"{"beams": 12}"#, "scan.beams"),
            (
                r#"{"beams": 360, "invalid_rate": 1.5}"#,
                "scan.invalid_rate",
            ),
            (r#"{"range_min": 4.0}"#, "scan.range_min"),
            (r#"{"noise_rel": -0.1}"#, "scan.noise_rel"),
        ] {
            let err = serde_json::from_str::<ScanModel>(json).unwrap_err();
            assert!(err.to_string().contains(field), "{json}: {err}");
        }
        let drive = DriveModel {
            command_latency: 9,
            ..DriveModel::default()
        };
        assert!(drive.validate().unwrap_err().contains("command_latency"));
    }
}
