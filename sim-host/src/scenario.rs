//! Scenarios as data: the world's walls, obstacles and their motion, the robot's start pose and the
//! goal rules, read from a TOML file (format: the crate README, section "Scenario files").
//!
//! Parsing runs in two passes: serde reads the file into `*File` structs that keep the span of every
//! value that is checked later (`toml::Spanned`), then [`Scenario::from_toml_str`] validates them
//! into the plain [`Scenario`] used by the simulator. Every error carries the origin (file name),
//! the line and column, and the field it is about.

use std::fmt;
use std::path::{Path, PathBuf};

use policy_core::state::Pose;
use serde::{Deserialize, Serialize};
use toml::Spanned;

/// The scenario files that ship with the crate: the paper's Fig. 7 (a), (b), (c) (SPEC section 5),
/// then (b) at the ROBOTIS stage 3 speed and a crowd of random walkers (issue 12).
pub const BUILTIN: [(&str, &str); 5] = [
    ("static", include_str!("../scenarios/static.toml")),
    ("dynamic", include_str!("../scenarios/dynamic.toml")),
    ("complex", include_str!("../scenarios/complex.toml")),
    (
        "dynamic-robotis",
        include_str!("../scenarios/dynamic-robotis.toml"),
    ),
    ("crowd", include_str!("../scenarios/crowd.toml")),
];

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

/// The built-in scenarios' names, comma-separated.
pub fn builtin_names() -> String {
    BUILTIN.map(|(name, _)| name).join(", ")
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

/// A wall: a box (`rapier2d` cuboid collider).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Wall {
    /// Centre (m, world frame).
    pub center: [f32; 2],
    /// Length along the wall's own x axis and thickness (m).
    pub size: [f32; 2],
    /// Rotation of the wall's x axis from world +x (rad, counter-clockwise).
    pub yaw: f32,
}

/// How an obstacle moves. Motion runs on the simulated clock (`time`, s since reset).
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Motion {
    /// Does not move.
    Static,
    /// Circles `center` at `angular_speed` (rad/s, + = counter-clockwise): the position at time t is
    /// the start position rotated by `angular_speed * t` about `center`.
    Orbit {
        /// Centre of the orbit (m).
        center: [f32; 2],
        /// Angular speed (rad/s, + = counter-clockwise).
        angular_speed: f32,
    },
    /// Moves at constant `speed` along a heading drawn uniformly from [0, 2 pi) at reset and again
    /// after intervals drawn uniformly from `turn_interval`; bounces (mirror reflection) off walls and
    /// other obstacles. Draws come from the environment's seeded generator.
    RandomWalk {
        /// Speed (m/s).
        speed: f32,
        /// Range [min, max] of the time between heading changes (s).
        turn_interval: [f32; 2],
    },
}

/// A cylinder obstacle (`rapier2d` ball collider).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Obstacle {
    /// Start position of the centre (m).
    pub center: [f32; 2],
    /// Radius (m).
    pub radius: f32,
    /// How it moves.
    pub motion: Motion,
}

/// Where goals appear (SPEC section 4).
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum GoalRule {
    /// ROBOTIS stages 1-3: x and y each drawn uniformly from `grid`; a draw is rejected when it lies
    /// within `clearance` (box: |dx| <= c and |dy| <= c) of an obstacle's start position or of a point
    /// in `avoid`, or within `previous_clearance` (box: |dx| < p and |dy| < p) of the previous goal.
    /// The first goal of an episode is `first`.
    Grid {
        /// Candidate coordinates (m), used for both x and y.
        grid: Vec<f32>,
        /// The first goal of every episode (m).
        first: [f32; 2],
        /// Half-width of the box around obstacle start positions and `avoid` points (m, inclusive).
        clearance: f32,
        /// Extra points to keep goals away from (m), e.g. the robot's start.
        avoid: Vec<[f32; 2]>,
        /// Half-width of the box around the previous goal (m, exclusive).
        previous_clearance: f32,
        /// Distance (m, inclusive) from every orbiting obstacle's circle (the path of its centre)
        /// within which no goal may appear: `| |p - center| - orbit radius | <= orbit_clearance`.
        /// 0 (the default, and ROBOTIS's rule) turns it off.
        orbit_clearance: f32,
    },
    /// ROBOTIS stage 4: goals drawn uniformly from a fixed list, never the same index twice running.
    /// The first goal of an episode is `x[first_index], y[first_index]`.
    List {
        /// x of each goal (m).
        x: Vec<f32>,
        /// y of each goal (m), as many as `x`.
        y: Vec<f32>,
        /// Index of the first goal of every episode.
        first_index: usize,
    },
}

/// The robot's start pose.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct RobotStart {
    /// Start pose: x, y (m), yaw (rad).
    pub start: Pose,
}

/// A validated scenario: everything that differs between the paper's worlds, as data.
///
/// Serialising it (`toml::to_string`) gives a file that [`Scenario::from_toml_str`] reads back.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Scenario {
    /// Short name (`static`, `dynamic`, `complex`, or the user's).
    pub name: String,
    /// One line saying what the scenario is and where its geometry comes from.
    pub description: String,
    /// The robot.
    pub robot: RobotStart,
    /// The walls (boxes).
    pub walls: Vec<Wall>,
    /// The cylinders.
    pub obstacles: Vec<Obstacle>,
    /// The goal rule.
    pub goals: GoalRule,
    /// An episode is *completed* when it is collision-free and reaches at least this many goals
    /// (the gaming-proof figure beside the paper's success rate: circling in place is
    /// collision-free but completes nothing). Default 1; each shipped scenario sets its own from
    /// the oracle controller's goals per episode (`docs/results/baselines/`).
    pub completion_goals: u32,
}

// ---- file structs (spans kept for validation) ----

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ScenarioFile {
    name: Spanned<String>,
    #[serde(default)]
    description: String,
    robot: RobotFile,
    #[serde(default)]
    walls: Vec<WallFile>,
    #[serde(default)]
    obstacles: Vec<ObstacleFile>,
    goals: GoalsFile,
    completion_goals: Option<Spanned<i64>>,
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
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct MotionFile {
    kind: Spanned<MotionKind>,
    center: Option<Spanned<[f32; 2]>>,
    angular_speed: Option<Spanned<f32>>,
    speed: Option<Spanned<f32>>,
    turn_interval: Option<Spanned<[f32; 2]>>,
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
        span: std::ops::Range<usize>,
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

fn finite2(v: [f32; 2]) -> bool {
    v.iter().all(|x| x.is_finite())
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

    /// The scenario's name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The axis-aligned box holding every wall and obstacle start position: (min x, min y, max x, max y).
    pub fn bounds(&self) -> (f32, f32, f32, f32) {
        let mut b = (
            f32::INFINITY,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::NEG_INFINITY,
        );
        let mut add = |x: f32, y: f32| {
            b.0 = b.0.min(x);
            b.1 = b.1.min(y);
            b.2 = b.2.max(x);
            b.3 = b.3.max(y);
        };
        for w in &self.walls {
            for c in wall_corners(w) {
                add(c[0], c[1]);
            }
        }
        for o in &self.obstacles {
            add(o.center[0] - o.radius, o.center[1] - o.radius);
            add(o.center[0] + o.radius, o.center[1] + o.radius);
        }
        add(self.robot.start.x, self.robot.start.y);
        b
    }
}

/// The four corners of a wall (m), counter-clockwise.
pub fn wall_corners(w: &Wall) -> [[f32; 2]; 4] {
    let (s, c) = w.yaw.sin_cos();
    let (hx, hy) = (0.5 * w.size[0], 0.5 * w.size[1]);
    [(-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy)]
        .map(|(x, y)| [w.center[0] + c * x - s * y, w.center[1] + s * x + c * y])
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

fn validate(ctx: &Ctx<'_>, file: ScenarioFile) -> Result<Scenario, ScenarioError> {
    if file.name.get_ref().trim().is_empty() {
        return ctx.invalid(file.name.span(), "name", "must not be empty");
    }
    let start = file.robot.start.get_ref();
    if !(start.x.is_finite() && start.y.is_finite() && start.yaw.is_finite()) {
        return ctx.invalid(
            file.robot.start.span(),
            "robot.start",
            "x, y and yaw must be finite",
        );
    }
    let start = Pose {
        x: start.x,
        y: start.y,
        yaw: start.yaw,
    };

    let mut walls = Vec::with_capacity(file.walls.len());
    for (i, w) in file.walls.iter().enumerate() {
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
        walls.push(Wall {
            center: *w.center.get_ref(),
            size,
            yaw,
        });
    }

    let mut obstacles = Vec::with_capacity(file.obstacles.len());
    for (i, o) in file.obstacles.iter().enumerate() {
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
        obstacles.push(Obstacle {
            center: *o.center.get_ref(),
            radius,
            motion,
        });
    }

    let goals = validate_goals(ctx, &file.goals, &obstacles)?;
    let completion_goals = match &file.completion_goals {
        None => 1,
        Some(s) => match u32::try_from(*s.get_ref()) {
            Ok(n) if n >= 1 => n,
            _ => {
                return ctx.invalid(
                    s.span(),
                    "completion_goals",
                    format!("must be a whole number >= 1, got {}", s.get_ref()),
                );
            }
        },
    };
    Ok(Scenario {
        name: file.name.into_inner(),
        description: file.description,
        robot: RobotStart { start },
        walls,
        obstacles,
        goals,
        completion_goals,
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
    // Fields that belong to another kind are refused, so that a typo in `kind` is not silent.
    let foreign: &[(&str, Option<std::ops::Range<usize>>)] = &[
        ("center", f.center.as_ref().map(Spanned::span)),
        ("angular_speed", f.angular_speed.as_ref().map(Spanned::span)),
        ("speed", f.speed.as_ref().map(Spanned::span)),
        ("turn_interval", f.turn_interval.as_ref().map(Spanned::span)),
    ];
    let allowed: &[&str] = match kind {
        MotionKind::Static => &[],
        MotionKind::Orbit => &["center", "angular_speed"],
        MotionKind::RandomWalk => &["speed", "turn_interval"],
    };
    for (name, span) in foreign {
        if let Some(span) = span
            && !allowed.contains(name)
        {
            return ctx.invalid(
                span.clone(),
                path(name),
                format!("not a field of motion kind `{}`", kind_name(kind)),
            );
        }
    }
    let need = |v: &Option<Spanned<f32>>, name: &str| -> Result<f32, ScenarioError> {
        match v {
            Some(s) if s.get_ref().is_finite() => Ok(*s.get_ref()),
            Some(s) => ctx.invalid(s.span(), path(name), "must be finite"),
            None => ctx.invalid(
                m.span(),
                path(name),
                format!("missing: motion kind `{}` needs it", kind_name(kind)),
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
    })
}

fn kind_name(k: MotionKind) -> &'static str {
    match k {
        MotionKind::Static => "static",
        MotionKind::Orbit => "orbit",
        MotionKind::RandomWalk => "random_walk",
    }
}

fn validate_goals(
    ctx: &Ctx<'_>,
    g: &GoalsFile,
    obstacles: &[Obstacle],
) -> Result<GoalRule, ScenarioError> {
    let kind = *g.kind.get_ref();
    let (kind_str, allowed): (&str, &[&str]) = match kind {
        GoalKind::Grid => (
            "grid",
            &[
                "grid",
                "first",
                "clearance",
                "avoid",
                "previous_clearance",
                "orbit_clearance",
            ],
        ),
        GoalKind::List => ("list", &["x", "y", "first_index"]),
    };
    let present: [(&str, Option<std::ops::Range<usize>>); 9] = [
        ("grid", g.grid.as_ref().map(Spanned::span)),
        ("first", g.first.as_ref().map(Spanned::span)),
        ("clearance", g.clearance.as_ref().map(Spanned::span)),
        ("avoid", g.avoid.as_ref().map(Spanned::span)),
        (
            "previous_clearance",
            g.previous_clearance.as_ref().map(Spanned::span),
        ),
        (
            "orbit_clearance",
            g.orbit_clearance.as_ref().map(Spanned::span),
        ),
        ("x", g.x.as_ref().map(Spanned::span)),
        ("y", g.y.as_ref().map(Spanned::span)),
        ("first_index", g.first_index.as_ref().map(Spanned::span)),
    ];
    for (name, span) in &present {
        if let Some(span) = span
            && !allowed.contains(name)
        {
            return ctx.invalid(
                span.clone(),
                format!("goals.{name}"),
                format!("not a field of goal kind `{kind_str}`"),
            );
        }
    }
    let missing = |name: &str| {
        ctx.invalid::<GoalRule>(
            g.kind.span(),
            format!("goals.{name}"),
            format!("missing: goal kind `{kind_str}` needs it"),
        )
    };
    match kind {
        GoalKind::Grid => {
            let Some(grid) = &g.grid else {
                return missing("grid");
            };
            if grid.get_ref().is_empty() || !grid.get_ref().iter().all(|v| v.is_finite()) {
                return ctx.invalid(
                    grid.span(),
                    "goals.grid",
                    "must be a non-empty list of finite numbers",
                );
            }
            let Some(first) = &g.first else {
                return missing("first");
            };
            if !finite2(*first.get_ref()) {
                return ctx.invalid(first.span(), "goals.first", "must be finite");
            }
            let nonneg = |v: &Option<Spanned<f32>>, name: &str| -> Result<f32, ScenarioError> {
                match v {
                    None => Ok(0.0),
                    Some(s) if s.get_ref().is_finite() && *s.get_ref() >= 0.0 => Ok(*s.get_ref()),
                    Some(s) => ctx.invalid(
                        s.span(),
                        format!("goals.{name}"),
                        format!("must be >= 0, got {}", s.get_ref()),
                    ),
                }
            };
            let clearance = nonneg(&g.clearance, "clearance")?;
            let previous_clearance = nonneg(&g.previous_clearance, "previous_clearance")?;
            let orbit_clearance = nonneg(&g.orbit_clearance, "orbit_clearance")?;
            let avoid = g
                .avoid
                .as_ref()
                .map(|a| a.get_ref().clone())
                .unwrap_or_default();
            if let Some(a) = &g.avoid
                && !a.get_ref().iter().all(|p| finite2(*p))
            {
                return ctx.invalid(a.span(), "goals.avoid", "must be finite");
            }
            let rule = GoalRule::Grid {
                grid: grid.get_ref().clone(),
                first: *first.get_ref(),
                clearance,
                avoid,
                previous_clearance,
                orbit_clearance,
            };
            if crate::goals::admissible_grid(&rule, obstacles).is_empty() {
                return ctx.invalid(
                    grid.span(),
                    "goals.grid",
                    "every grid point is rejected by `clearance` or `orbit_clearance`: no goal can be spawned",
                );
            }
            Ok(rule)
        }
        GoalKind::List => {
            let Some(x) = &g.x else { return missing("x") };
            let Some(y) = &g.y else { return missing("y") };
            if x.get_ref().len() < 2 {
                return ctx.invalid(
                    x.span(),
                    "goals.x",
                    format!(
                        "needs at least 2 goals (never the same twice running), got {}",
                        x.get_ref().len()
                    ),
                );
            }
            if y.get_ref().len() != x.get_ref().len() {
                return ctx.invalid(
                    y.span(),
                    "goals.y",
                    format!(
                        "has {} values but goals.x has {}",
                        y.get_ref().len(),
                        x.get_ref().len()
                    ),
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
                    Ok(i) if i < x.get_ref().len() => i,
                    _ => {
                        return ctx.invalid(
                            s.span(),
                            "goals.first_index",
                            format!("must be in 0..{}, got {}", x.get_ref().len(), s.get_ref()),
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
