//! Reading a scenario from a TOML file (format: the crate README, section "Scenario files") and
//! saying where it is wrong.
//!
//! Parsing runs in two passes: serde reads the file into `*File` structs that keep the span of every
//! value that is checked later (`toml::Spanned`), then [`Scenario::from_toml_str`] validates them
//! into the plain [`Scenario`] used by the simulator. Every error carries the origin (file name),
//! the line and column, and the field it is about.

use std::fmt;
use std::ops::Range;
use std::path::{Path, PathBuf};

use policy_core::state::Pose;
use serde::Deserialize;
use toml::Spanned;

use crate::goals::admissible_grid;
use crate::scenario::{
    BUILTIN, GoalRule, Motion, Obstacle, RobotStart, Scenario, Wall, builtin_names,
};

/// Why a scenario could not be loaded.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ScenarioError {
    /// The file could not be read.
    #[error("cannot read scenario file {}: {source}", path.display())]
    Io {
        /// The path that was given.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The name is neither a built-in scenario nor an existing `.toml` path.
    #[error(
        "unknown scenario `{name}`: expected one of {}, or a path to a .toml file",
        builtin_names()
    )]
    UnknownBuiltin {
        /// The name that was given.
        name: String,
    },
    /// The text is not valid TOML, or has an unknown field, a missing field or a wrong type.
    #[error("{origin}:{line}:{column}: {}{message}", field_prefix(field))]
    Syntax {
        /// Where the text came from (a file name or `builtin:<name>`).
        origin: String,
        /// 1-based line of the offending value (0 when toml gave no position).
        line: usize,
        /// 1-based column of the offending value (0 when toml gave no position).
        column: usize,
        /// The key the error is about, when it can be told.
        field: Option<String>,
        /// toml's message.
        message: String,
    },
    /// The TOML is well-formed but a value is not a valid scenario (a negative radius, ...).
    #[error("{origin}:{line}:{column}: field `{field}`: {message}")]
    Invalid {
        /// Where the text came from.
        origin: String,
        /// 1-based line of the offending value.
        line: usize,
        /// 1-based column of the offending value.
        column: usize,
        /// Path of the field, e.g. `obstacles[2].radius`.
        field: String,
        /// What is wrong with it.
        message: String,
    },
}

fn field_prefix(field: &Option<String>) -> String {
    match field {
        Some(f) => format!("field `{f}`: "),
        None => String::new(),
    }
}

impl ScenarioError {
    /// The field the error is about, if any.
    pub fn field(&self) -> Option<&str> {
        match self {
            Self::Syntax { field, .. } => field.as_deref(),
            Self::Invalid { field, .. } => Some(field),
            _ => None,
        }
    }

    /// The 1-based line the error is about, if any.
    pub fn line(&self) -> Option<usize> {
        match self {
            Self::Syntax { line, .. } | Self::Invalid { line, .. } => Some(*line),
            _ => None,
        }
    }
}

impl Scenario {
    /// One of the scenarios that ship with the crate ([`BUILTIN`]).
    pub fn builtin(name: &str) -> Result<Scenario, ScenarioError> {
        let (_, text) = BUILTIN.iter().find(|(n, _)| *n == name).ok_or_else(|| {
            ScenarioError::UnknownBuiltin {
                name: name.to_string(),
            }
        })?;
        Self::from_toml_str(text, &format!("builtin:{name}"))
    }

    /// Reads a scenario file.
    pub fn from_path(path: &Path) -> Result<Scenario, ScenarioError> {
        let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_toml_str(&text, &path.display().to_string())
    }

    /// Parses and validates scenario text; `origin` names it in errors (a file name).
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Scenario, ScenarioError> {
        let ctx = Ctx { text, origin };
        let file: ScenarioFile = toml::from_str(text).map_err(|e| ctx.syntax(e))?;
        validate(&ctx, file)
    }
}

/// A builtin name (`static`, `dynamic`, `complex`) or a path to a `.toml` scenario file.
pub fn load_scenario(name_or_path: &str) -> Result<Scenario, ScenarioError> {
    if BUILTIN.iter().any(|(n, _)| *n == name_or_path) {
        return Scenario::builtin(name_or_path);
    }
    let path = Path::new(name_or_path);
    if path.extension().is_some_and(|e| e == "toml") || path.exists() {
        return Scenario::from_path(path);
    }
    Err(ScenarioError::UnknownBuiltin {
        name: name_or_path.to_string(),
    })
}

// ---- file structs (spans kept for validation) ----

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ScenarioFile {
    name: Spanned<String>,
    #[serde(default)]
    description: String,
    robot: Option<Spanned<RobotFile>>,
    #[serde(default)]
    walls: Vec<WallFile>,
    #[serde(default)]
    obstacles: Vec<ObstacleFile>,
    goals: Option<Spanned<GoalsFile>>,
    completion_goals: Option<Spanned<i64>>,
    /// A drawn world's ranges (`crate::drawn`): then no robot, walls, obstacles or goals.
    drawn: Option<Spanned<DrawnFile>>,
    /// The LIDAR the scenario is meant with: a preset name or a table (`crate::ScanModel`, checked
    /// as it is read).
    scan: Option<crate::ScanModel>,
    /// The drive the scenario is meant with (`crate::DriveModel`).
    drive: Option<Spanned<crate::DriveModel>>,
}

/// `[drawn]`: every field optional (default: `DrawnWorlds::default`).
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct DrawnFile {
    room: Option<Spanned<[f32; 2]>>,
    boxes: Option<Spanned<[i64; 2]>>,
    box_size: Option<Spanned<[f32; 2]>>,
    cylinders: Option<Spanned<[i64; 2]>>,
    radius: Option<Spanned<[f32; 2]>>,
    orbiters: Option<Spanned<[i64; 2]>>,
    orbit_radius: Option<Spanned<[f32; 2]>>,
    orbit_speed: Option<Spanned<[f32; 2]>>,
    walkers: Option<Spanned<[i64; 2]>>,
    walker_speed: Option<Spanned<[f32; 2]>>,
    turn_interval: Option<Spanned<[f32; 2]>>,
    pedestrians: Option<Spanned<[i64; 2]>>,
    pedestrian_speed: Option<Spanned<[f32; 2]>>,
    pedestrian_radius: Option<Spanned<[f32; 2]>>,
    invisible_share: Option<Spanned<f32>>,
    clearance: Option<Spanned<f32>>,
    goal_spacing: Option<Spanned<f32>>,
    goal_clearance: Option<Spanned<f32>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RobotFile {
    start: Spanned<PoseFile>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct PoseFile {
    x: f32,
    y: f32,
    #[serde(default)]
    yaw: f32,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct WallFile {
    center: Spanned<[f32; 2]>,
    size: Spanned<[f32; 2]>,
    yaw: Option<Spanned<f32>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ObstacleFile {
    center: Spanned<[f32; 2]>,
    radius: Spanned<f32>,
    motion: Option<Spanned<MotionFile>>,
}

#[derive(Deserialize, Clone, Copy, PartialEq, Debug)]
#[serde(rename_all = "snake_case")]
enum MotionKind {
    Static,
    Orbit,
    RandomWalk,
    Pedestrian,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct MotionFile {
    kind: Spanned<MotionKind>,
    center: Option<Spanned<[f32; 2]>>,
    angular_speed: Option<Spanned<f32>>,
    speed: Option<Spanned<f32>>,
    turn_interval: Option<Spanned<[f32; 2]>>,
    sees_robot: Option<Spanned<bool>>,
}

#[derive(Deserialize, Clone, Copy, PartialEq, Debug)]
#[serde(rename_all = "snake_case")]
enum GoalKind {
    Grid,
    List,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct GoalsFile {
    kind: Spanned<GoalKind>,
    grid: Option<Spanned<Vec<f32>>>,
    first: Option<Spanned<[f32; 2]>>,
    clearance: Option<Spanned<f32>>,
    avoid: Option<Spanned<Vec<[f32; 2]>>>,
    previous_clearance: Option<Spanned<f32>>,
    orbit_clearance: Option<Spanned<f32>>,
    x: Option<Spanned<Vec<f32>>>,
    y: Option<Spanned<Vec<f32>>>,
    first_index: Option<Spanned<i64>>,
}

/// Turns byte offsets into line/column and builds errors.
struct Ctx<'a> {
    text: &'a str,
    origin: &'a str,
}

impl Ctx<'_> {
    fn line_col(&self, offset: usize) -> (usize, usize) {
        let offset = offset.min(self.text.len());
        let before = &self.text[..offset];
        let line = before.matches('\n').count() + 1;
        let column = before.rfind('\n').map_or(offset, |nl| offset - nl - 1) + 1;
        (line, column)
    }

    fn invalid<T>(
        &self,
        span: Range<usize>,
        field: impl fmt::Display,
        message: impl fmt::Display,
    ) -> Result<T, ScenarioError> {
        let (line, column) = self.line_col(span.start);
        Err(ScenarioError::Invalid {
            origin: self.origin.to_string(),
            line,
            column,
            field: field.to_string(),
            message: message.to_string(),
        })
    }

    fn syntax(&self, err: toml::de::Error) -> ScenarioError {
        let message = err.message().trim().to_string();
        let (line, column, key) = match err.span() {
            Some(span) => {
                let (l, c) = self.line_col(span.start);
                (l, c, key_before(self.text, span.start))
            }
            None => (0, 0, None),
        };
        // "unknown field `x`" / "missing field `x`" name the field in the message itself.
        let named = ["unknown field `", "missing field `", "duplicate key `"]
            .iter()
            .find_map(|p| {
                message
                    .strip_prefix(p)
                    .and_then(|rest| rest.split('`').next())
                    .map(str::to_string)
            });
        ScenarioError::Syntax {
            origin: self.origin.to_string(),
            line,
            column,
            field: named.or(key),
            message,
        }
    }
}

/// The key whose value starts at `offset` (`key = value`, also inside an inline table), if any.
fn key_before(text: &str, offset: usize) -> Option<String> {
    let offset = offset.min(text.len());
    let line_start = text[..offset].rfind('\n').map_or(0, |i| i + 1);
    let before = &text[line_start..offset];
    let eq = before.rfind('=')?;
    let key = before[..eq]
        .trim_end()
        .rsplit(|c: char| c == '{' || c == ',' || c.is_whitespace())
        .next()?
        .trim_matches('"');
    (!key.is_empty()).then(|| key.to_string())
}

/// The span of an optional value, when the file has it.
fn span_of<T>(value: &Option<Spanned<T>>) -> Option<Range<usize>> {
    value.as_ref().map(Spanned::span)
}

fn finite2(v: [f32; 2]) -> bool {
    v.iter().all(|x| x.is_finite())
}

impl MotionKind {
    /// The name a file spells it with.
    fn name(self) -> &'static str {
        match self {
            Self::Static => "static",
            Self::Orbit => "orbit",
            Self::RandomWalk => "random_walk",
            Self::Pedestrian => "pedestrian",
        }
    }

    /// The optional fields of [`MotionFile`] that this kind uses.
    fn fields(self) -> &'static [&'static str] {
        match self {
            Self::Static => &[],
            Self::Orbit => &["center", "angular_speed"],
            Self::RandomWalk => &["speed", "turn_interval"],
            Self::Pedestrian => &["speed", "sees_robot"],
        }
    }
}

impl MotionFile {
    /// Every optional field with its span when present, in file-format order.
    fn present(&self) -> [(&'static str, Option<Range<usize>>); 5] {
        [
            ("center", span_of(&self.center)),
            ("angular_speed", span_of(&self.angular_speed)),
            ("speed", span_of(&self.speed)),
            ("turn_interval", span_of(&self.turn_interval)),
            ("sees_robot", span_of(&self.sees_robot)),
        ]
    }
}

impl GoalKind {
    /// The name a file spells it with.
    fn name(self) -> &'static str {
        match self {
            Self::Grid => "grid",
            Self::List => "list",
        }
    }

    /// The optional fields of [`GoalsFile`] that this kind uses.
    fn fields(self) -> &'static [&'static str] {
        match self {
            Self::Grid => &[
                "grid",
                "first",
                "clearance",
                "avoid",
                "previous_clearance",
                "orbit_clearance",
            ],
            Self::List => &["x", "y", "first_index"],
        }
    }
}

impl GoalsFile {
    /// Every optional field with its span when present, in file-format order.
    fn present(&self) -> [(&'static str, Option<Range<usize>>); 9] {
        [
            ("grid", span_of(&self.grid)),
            ("first", span_of(&self.first)),
            ("clearance", span_of(&self.clearance)),
            ("avoid", span_of(&self.avoid)),
            ("previous_clearance", span_of(&self.previous_clearance)),
            ("orbit_clearance", span_of(&self.orbit_clearance)),
            ("x", span_of(&self.x)),
            ("y", span_of(&self.y)),
            ("first_index", span_of(&self.first_index)),
        ]
    }
}

/// Refuses the first field in `present` that is not in `allowed` (it belongs to another kind), so
/// that a typo in `kind` is not silent. `path` turns a field name into its path in the file;
/// `kind` says which kind was given, e.g. ``goal kind `grid` ``.
fn refuse_fields_of_other_kinds(
    ctx: &Ctx<'_>,
    present: &[(&str, Option<Range<usize>>)],
    allowed: &[&str],
    path: impl Fn(&str) -> String,
    kind: &str,
) -> Result<(), ScenarioError> {
    for (name, span) in present {
        if let Some(span) = span
            && !allowed.contains(name)
        {
            return ctx.invalid(span.clone(), path(name), format!("not a field of {kind}"));
        }
    }
    Ok(())
}

fn validate(ctx: &Ctx<'_>, file: ScenarioFile) -> Result<Scenario, ScenarioError> {
    if file.name.get_ref().trim().is_empty() {
        return ctx.invalid(file.name.span(), "name", "must not be empty");
    }
    let completion_goals = validate_completion_goals(ctx, file.completion_goals.as_ref())?;
    let scan = file.scan;
    let drive = match &file.drive {
        Some(d) => match d.get_ref().validate() {
            Ok(()) => Some(*d.get_ref()),
            Err(e) => return ctx.invalid(d.span(), "drive", e),
        },
        None => None,
    };
    if let Some(drawn) = &file.drawn {
        // A drawn world has no fixed parts.
        if let Some(r) = &file.robot {
            return ctx.invalid(r.span(), "robot", "not with [drawn]: the start is drawn");
        }
        if let Some(g) = &file.goals {
            return ctx.invalid(g.span(), "goals", "not with [drawn]: the goals are drawn");
        }
        if !file.walls.is_empty() || !file.obstacles.is_empty() {
            return ctx.invalid(
                drawn.span(),
                "drawn",
                "a drawn world takes no [[walls]] or [[obstacles]]: they are drawn",
            );
        }
        let spec = validate_drawn(ctx, drawn.get_ref())?;
        let name = file.name.into_inner();
        let first = spec.draw(
            0,
            crate::drawn::DEFAULT_ROBOT_RADIUS,
            &name,
            completion_goals,
        );
        return Ok(Scenario {
            description: if file.description.is_empty() {
                first.description.clone()
            } else {
                file.description
            },
            drawn: Some(spec),
            scan,
            drive,
            ..first
        });
    }
    let Some(robot) = &file.robot else {
        return ctx.invalid(
            file.name.span(),
            "robot",
            "missing: a scenario needs [robot]",
        );
    };
    let Some(goals_file) = &file.goals else {
        return ctx.invalid(
            file.name.span(),
            "goals",
            "missing: a scenario needs [goals]",
        );
    };
    let start = validate_start(ctx, &robot.get_ref().start)?;
    let walls = (file.walls.iter().enumerate())
        .map(|(i, w)| validate_wall(ctx, i, w))
        .collect::<Result<Vec<_>, _>>()?;
    let obstacles = (file.obstacles.iter().enumerate())
        .map(|(i, o)| validate_obstacle(ctx, i, o))
        .collect::<Result<Vec<_>, _>>()?;
    let goals = validate_goals(ctx, goals_file.get_ref(), &obstacles)?;
    Ok(Scenario {
        name: file.name.into_inner(),
        description: file.description,
        robot: RobotStart { start },
        walls,
        obstacles,
        goals,
        completion_goals,
        drawn: None,
        scan,
        drive,
    })
}

/// `[drawn]`'s ranges: each `[min, max]` with `0 <= min <= max` (lengths and speeds > 0 where a
/// zero makes no world), counts at most 50.
fn validate_drawn(
    ctx: &Ctx<'_>,
    f: &DrawnFile,
) -> Result<crate::drawn::DrawnWorlds, ScenarioError> {
    let d = crate::drawn::DrawnWorlds::default();
    let spec = crate::drawn::DrawnWorlds {
        room: drawn_span(ctx, "room", &f.room, d.room, true)?,
        boxes: drawn_count(ctx, "boxes", &f.boxes, d.boxes)?,
        box_size: drawn_span(ctx, "box_size", &f.box_size, d.box_size, true)?,
        cylinders: drawn_count(ctx, "cylinders", &f.cylinders, d.cylinders)?,
        radius: drawn_span(ctx, "radius", &f.radius, d.radius, true)?,
        orbiters: drawn_count(ctx, "orbiters", &f.orbiters, d.orbiters)?,
        orbit_radius: drawn_span(ctx, "orbit_radius", &f.orbit_radius, d.orbit_radius, true)?,
        orbit_speed: drawn_span(ctx, "orbit_speed", &f.orbit_speed, d.orbit_speed, false)?,
        walkers: drawn_count(ctx, "walkers", &f.walkers, d.walkers)?,
        walker_speed: drawn_span(ctx, "walker_speed", &f.walker_speed, d.walker_speed, false)?,
        turn_interval: drawn_span(
            ctx,
            "turn_interval",
            &f.turn_interval,
            d.turn_interval,
            true,
        )?,
        pedestrians: drawn_count(ctx, "pedestrians", &f.pedestrians, d.pedestrians)?,
        pedestrian_speed: drawn_span(
            ctx,
            "pedestrian_speed",
            &f.pedestrian_speed,
            d.pedestrian_speed,
            true,
        )?,
        pedestrian_radius: drawn_span(
            ctx,
            "pedestrian_radius",
            &f.pedestrian_radius,
            d.pedestrian_radius,
            true,
        )?,
        invisible_share: drawn_share(ctx, &f.invisible_share, d.invisible_share)?,
        clearance: drawn_length(ctx, "clearance", &f.clearance, d.clearance)?,
        goal_spacing: drawn_length(ctx, "goal_spacing", &f.goal_spacing, d.goal_spacing)?,
        goal_clearance: drawn_length(ctx, "goal_clearance", &f.goal_clearance, d.goal_clearance)?,
    };
    if spec.room[0] < 2.0 {
        let at = f.room.as_ref().map_or(0..0, Spanned::span);
        return ctx.invalid(
            at,
            "drawn.room",
            "the smallest room must be at least 2 m across",
        );
    }
    Ok(spec)
}

/// `drawn.{name}`, a range `[min, max]` with `0 <= min <= max` (`0 < min` where `positive`),
/// finite; `default` when the file lacks it.
fn drawn_span(
    ctx: &Ctx<'_>,
    name: &str,
    v: &Option<Spanned<[f32; 2]>>,
    default: [f32; 2],
    positive: bool,
) -> Result<[f32; 2], ScenarioError> {
    let Some(v) = v else { return Ok(default) };
    let [lo, hi] = *v.get_ref();
    let ok =
        lo.is_finite() && hi.is_finite() && lo <= hi && if positive { lo > 0.0 } else { lo >= 0.0 };
    if ok {
        Ok([lo, hi])
    } else {
        ctx.invalid(
            v.span(),
            format!("drawn.{name}"),
            format!(
                "must be [min, max] with {} <= min <= max, finite",
                if positive { "0 <" } else { "0" }
            ),
        )
    }
}

/// `drawn.{name}`, a count range `[min, max]` with `0 <= min <= max <= 50`; `default` when the
/// file lacks it.
fn drawn_count(
    ctx: &Ctx<'_>,
    name: &str,
    v: &Option<Spanned<[i64; 2]>>,
    default: [u32; 2],
) -> Result<[u32; 2], ScenarioError> {
    let Some(v) = v else { return Ok(default) };
    let [lo, hi] = *v.get_ref();
    if 0 <= lo && lo <= hi && hi <= 50 {
        Ok([lo as u32, hi as u32])
    } else {
        ctx.invalid(
            v.span(),
            format!("drawn.{name}"),
            "must be [min, max] with 0 <= min <= max <= 50",
        )
    }
}

/// `drawn.{name}`, a length > 0 (m); `default` when the file lacks it.
fn drawn_length(
    ctx: &Ctx<'_>,
    name: &str,
    v: &Option<Spanned<f32>>,
    default: f32,
) -> Result<f32, ScenarioError> {
    let Some(v) = v else { return Ok(default) };
    let x = *v.get_ref();
    if x.is_finite() && x > 0.0 {
        Ok(x)
    } else {
        ctx.invalid(
            v.span(),
            format!("drawn.{name}"),
            "must be a length > 0 (m)",
        )
    }
}

/// `drawn.invisible_share`, a share in [0, 1]; `default` when the file lacks it.
fn drawn_share(
    ctx: &Ctx<'_>,
    v: &Option<Spanned<f32>>,
    default: f32,
) -> Result<f32, ScenarioError> {
    match v {
        None => Ok(default),
        Some(v) if (0.0..=1.0).contains(v.get_ref()) => Ok(*v.get_ref()),
        Some(v) => ctx.invalid(
            v.span(),
            "drawn.invisible_share",
            "must be a share in [0, 1]",
        ),
    }
}

fn validate_start(ctx: &Ctx<'_>, start: &Spanned<PoseFile>) -> Result<Pose, ScenarioError> {
    let &PoseFile { x, y, yaw } = start.get_ref();
    if !(x.is_finite() && y.is_finite() && yaw.is_finite()) {
        return ctx.invalid(start.span(), "robot.start", "x, y and yaw must be finite");
    }
    Ok(Pose { x, y, yaw })
}

fn validate_wall(ctx: &Ctx<'_>, i: usize, w: &WallFile) -> Result<Wall, ScenarioError> {
    if !finite2(*w.center.get_ref()) {
        return ctx.invalid(
            w.center.span(),
            format!("walls[{i}].center"),
            "must be finite",
        );
    }
    let size = *w.size.get_ref();
    if !size.iter().all(|s| s.is_finite() && *s > 0.0) {
        return ctx.invalid(
            w.size.span(),
            format!("walls[{i}].size"),
            format!("length and thickness must be > 0, got {size:?}"),
        );
    }
    let yaw = match &w.yaw {
        None => 0.0,
        Some(y) if y.get_ref().is_finite() => *y.get_ref(),
        Some(y) => return ctx.invalid(y.span(), format!("walls[{i}].yaw"), "must be finite"),
    };
    Ok(Wall {
        center: *w.center.get_ref(),
        size,
        yaw,
    })
}

fn validate_obstacle(ctx: &Ctx<'_>, i: usize, o: &ObstacleFile) -> Result<Obstacle, ScenarioError> {
    if !finite2(*o.center.get_ref()) {
        return ctx.invalid(
            o.center.span(),
            format!("obstacles[{i}].center"),
            "must be finite",
        );
    }
    let radius = *o.radius.get_ref();
    if !(radius.is_finite() && radius > 0.0) {
        return ctx.invalid(
            o.radius.span(),
            format!("obstacles[{i}].radius"),
            format!("must be > 0, got {radius}"),
        );
    }
    let motion = match &o.motion {
        None => Motion::Static,
        Some(m) => validate_motion(ctx, i, m)?,
    };
    Ok(Obstacle {
        center: *o.center.get_ref(),
        radius,
        motion,
    })
}

fn validate_motion(
    ctx: &Ctx<'_>,
    i: usize,
    m: &Spanned<MotionFile>,
) -> Result<Motion, ScenarioError> {
    let f = m.get_ref();
    let kind = *f.kind.get_ref();
    let path = |name: &str| format!("obstacles[{i}].motion.{name}");
    refuse_fields_of_other_kinds(
        ctx,
        &f.present(),
        kind.fields(),
        path,
        &format!("motion kind `{}`", kind.name()),
    )?;
    let need = |v: &Option<Spanned<f32>>, name: &str| -> Result<f32, ScenarioError> {
        match v {
            Some(s) if s.get_ref().is_finite() => Ok(*s.get_ref()),
            Some(s) => ctx.invalid(s.span(), path(name), "must be finite"),
            None => ctx.invalid(
                m.span(),
                path(name),
                format!("missing: motion kind `{}` needs it", kind.name()),
            ),
        }
    };
    Ok(match kind {
        MotionKind::Static => Motion::Static,
        MotionKind::Orbit => {
            let center = match &f.center {
                Some(c) if finite2(*c.get_ref()) => *c.get_ref(),
                Some(c) => return ctx.invalid(c.span(), path("center"), "must be finite"),
                None => [0.0, 0.0],
            };
            Motion::Orbit {
                center,
                angular_speed: need(&f.angular_speed, "angular_speed")?,
            }
        }
        MotionKind::RandomWalk => {
            let speed = need(&f.speed, "speed")?;
            if speed < 0.0 {
                return ctx.invalid(
                    f.speed.as_ref().map_or(m.span(), Spanned::span),
                    path("speed"),
                    format!("must be >= 0, got {speed}"),
                );
            }
            let Some(ti) = &f.turn_interval else {
                return ctx.invalid(
                    m.span(),
                    path("turn_interval"),
                    "missing: motion kind `random_walk` needs it",
                );
            };
            let [a, b] = *ti.get_ref();
            if !(a.is_finite() && b.is_finite() && a > 0.0 && a <= b) {
                return ctx.invalid(
                    ti.span(),
                    path("turn_interval"),
                    format!("must be [min, max] with 0 < min <= max, got [{a}, {b}]"),
                );
            }
            Motion::RandomWalk {
                speed,
                turn_interval: [a, b],
            }
        }
        MotionKind::Pedestrian => {
            let speed = need(&f.speed, "speed")?;
            if speed <= 0.0 {
                return ctx.invalid(
                    f.speed.as_ref().map_or(m.span(), Spanned::span),
                    path("speed"),
                    format!("must be > 0, got {speed}"),
                );
            }
            Motion::Pedestrian {
                speed,
                sees_robot: f.sees_robot.as_ref().is_none_or(|s| *s.get_ref()),
            }
        }
    })
}

/// The goal rule: fields of the other kind are refused, then the kind's own fields are checked.
fn validate_goals(
    ctx: &Ctx<'_>,
    g: &GoalsFile,
    obstacles: &[Obstacle],
) -> Result<GoalRule, ScenarioError> {
    let kind = *g.kind.get_ref();
    refuse_fields_of_other_kinds(
        ctx,
        &g.present(),
        kind.fields(),
        |name| format!("goals.{name}"),
        &format!("goal kind `{}`", kind.name()),
    )?;
    match kind {
        GoalKind::Grid => validate_grid_goals(ctx, g, obstacles),
        GoalKind::List => validate_list_goals(ctx, g),
    }
}

/// A field that the goal kind needs: the error, at `kind`, when the file lacks it.
fn required_goal_field<'f, T>(
    ctx: &Ctx<'_>,
    g: &GoalsFile,
    value: &'f Option<Spanned<T>>,
    name: &str,
) -> Result<&'f Spanned<T>, ScenarioError> {
    match value {
        Some(v) => Ok(v),
        None => ctx.invalid(
            g.kind.span(),
            format!("goals.{name}"),
            format!("missing: goal kind `{}` needs it", g.kind.get_ref().name()),
        ),
    }
}

/// An optional non-negative distance of the grid rule: 0 when absent.
fn non_negative_goal_field(
    ctx: &Ctx<'_>,
    value: &Option<Spanned<f32>>,
    name: &str,
) -> Result<f32, ScenarioError> {
    match value {
        None => Ok(0.0),
        Some(s) if s.get_ref().is_finite() && *s.get_ref() >= 0.0 => Ok(*s.get_ref()),
        Some(s) => ctx.invalid(
            s.span(),
            format!("goals.{name}"),
            format!("must be >= 0, got {}", s.get_ref()),
        ),
    }
}

/// The ROBOTIS stage 1-3 grid rule; refused when no grid point is admissible.
fn validate_grid_goals(
    ctx: &Ctx<'_>,
    g: &GoalsFile,
    obstacles: &[Obstacle],
) -> Result<GoalRule, ScenarioError> {
    let grid = required_goal_field(ctx, g, &g.grid, "grid")?;
    if grid.get_ref().is_empty() || !grid.get_ref().iter().all(|v| v.is_finite()) {
        return ctx.invalid(
            grid.span(),
            "goals.grid",
            "must be a non-empty list of finite numbers",
        );
    }
    let first = required_goal_field(ctx, g, &g.first, "first")?;
    if !finite2(*first.get_ref()) {
        return ctx.invalid(first.span(), "goals.first", "must be finite");
    }
    let clearance = non_negative_goal_field(ctx, &g.clearance, "clearance")?;
    let previous_clearance =
        non_negative_goal_field(ctx, &g.previous_clearance, "previous_clearance")?;
    let orbit_clearance = non_negative_goal_field(ctx, &g.orbit_clearance, "orbit_clearance")?;
    let avoid = match &g.avoid {
        None => Vec::new(),
        Some(a) if a.get_ref().iter().all(|p| finite2(*p)) => a.get_ref().clone(),
        Some(a) => return ctx.invalid(a.span(), "goals.avoid", "must be finite"),
    };
    let rule = GoalRule::Grid {
        grid: grid.get_ref().clone(),
        first: *first.get_ref(),
        clearance,
        avoid,
        previous_clearance,
        orbit_clearance,
    };
    if admissible_grid(&rule, obstacles).is_empty() {
        return ctx.invalid(
            grid.span(),
            "goals.grid",
            "every grid point is rejected by `clearance` or `orbit_clearance`: no goal can be spawned",
        );
    }
    Ok(rule)
}

/// The ROBOTIS stage 4 list rule: at least two goals, as many y as x, a first index in the list.
fn validate_list_goals(ctx: &Ctx<'_>, g: &GoalsFile) -> Result<GoalRule, ScenarioError> {
    let x = required_goal_field(ctx, g, &g.x, "x")?;
    let y = required_goal_field(ctx, g, &g.y, "y")?;
    let n = x.get_ref().len();
    if n < 2 {
        return ctx.invalid(
            x.span(),
            "goals.x",
            format!("needs at least 2 goals (never the same twice running), got {n}"),
        );
    }
    if y.get_ref().len() != n {
        return ctx.invalid(
            y.span(),
            "goals.y",
            format!("has {} values but goals.x has {n}", y.get_ref().len()),
        );
    }
    for (name, v) in [("x", x), ("y", y)] {
        if !v.get_ref().iter().all(|c| c.is_finite()) {
            return ctx.invalid(v.span(), format!("goals.{name}"), "must be finite");
        }
    }
    let first_index = match &g.first_index {
        None => 0,
        Some(s) => match usize::try_from(*s.get_ref()) {
            Ok(i) if i < n => i,
            _ => {
                return ctx.invalid(
                    s.span(),
                    "goals.first_index",
                    format!("must be in 0..{n}, got {}", s.get_ref()),
                );
            }
        },
    };
    Ok(GoalRule::List {
        x: x.get_ref().clone(),
        y: y.get_ref().clone(),
        first_index,
    })
}

fn validate_completion_goals(
    ctx: &Ctx<'_>,
    value: Option<&Spanned<i64>>,
) -> Result<u32, ScenarioError> {
    let Some(s) = value else { return Ok(1) };
    match u32::try_from(*s.get_ref()) {
        Ok(n) if n >= 1 => Ok(n),
        _ => ctx.invalid(
            s.span(),
            "completion_goals",
            format!("must be a whole number >= 1, got {}", s.get_ref()),
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builtins_load() {
        for (name, _) in BUILTIN {
            let s = Scenario::builtin(name).unwrap();
            assert_eq!(s.name(), name);
        }
        assert!(matches!(
            Scenario::builtin("nope"),
            Err(ScenarioError::UnknownBuiltin { .. })
        ));
    }

    #[test]
    fn serialised_scenario_reads_back_equal() {
        for (name, _) in BUILTIN {
            let s = Scenario::builtin(name).unwrap();
            let text = toml::to_string(&s).unwrap();
            let back = Scenario::from_toml_str(&text, "roundtrip")
                .unwrap_or_else(|e| panic!("{e}\n{text}"));
            assert_eq!(s, back);
        }
    }

    #[test]
    fn completion_goals_defaults_to_one_and_must_be_positive() {
        let text = Scenario::builtin("static")
            .map(|s| toml::to_string(&s).unwrap())
            .unwrap();
        let without: String = text
            .lines()
            .filter(|l| !l.starts_with("completion_goals"))
            .map(|l| format!("{l}\n"))
            .collect();
        assert_eq!(
            Scenario::from_toml_str(&without, "t")
                .unwrap()
                .completion_goals,
            1
        );
        let zero = without.replacen("name =", "completion_goals = 0\nname =", 1);
        let err = Scenario::from_toml_str(&zero, "t").unwrap_err().to_string();
        assert!(
            err.contains("field `completion_goals`: must be a whole number >= 1, got 0"),
            "{err}"
        );
    }

    #[test]
    fn key_before_finds_plain_and_inline_keys() {
        let t = "a = 1\nmotion = { kind = \"orbit\", angular_speed = \"x\" }\n";
        let off = t.find("\"x\"").unwrap();
        assert_eq!(key_before(t, off).as_deref(), Some("angular_speed"));
        assert_eq!(key_before(t, 4).as_deref(), Some("a"));
    }
}
