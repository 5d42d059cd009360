//! Scenarios as data: the world's walls, obstacles and their motion, the robot's start pose and the
//! goal rules (docs/SPEC.md section 5), and the scenario files that ship with the crate
//! ([`BUILTIN`]).
//!
//! These are the plain types the simulator uses. [`file`] reads them from TOML (format: the crate
//! README, section "Scenario files") and says where a file is wrong; it depends on this module,
//! never the other way round.

use policy_core::state::Pose;
use serde::Serialize;

/// The scenario files that ship with the crate: the paper's Fig. 7 (a), (b), (c) (docs/SPEC.md
/// section 5), then (b) at the ROBOTIS stage 3 speed, a crowd of random walkers (worlds where
/// avoiding obstacles whose paths are not known in advance is possible and needed), worlds
/// drawn anew each episode (`crate::drawn`), pedestrians who see the robot or not
/// (`crate::pedestrians`), the generalist's training ground (drawn worlds with all of these), and
/// a floor of rooms larger than the LIDAR's range, for a planner's paths (`crate::planner`), and
/// an open floor where the LIDAR sees nothing, for the detour to far goals.
pub const BUILTIN: [(&str, &str); 11] = [
    ("static", include_str!("../scenarios/static.toml")),
    ("dynamic", include_str!("../scenarios/dynamic.toml")),
    ("complex", include_str!("../scenarios/complex.toml")),
    (
        "dynamic-robotis",
        include_str!("../scenarios/dynamic-robotis.toml"),
    ),
    ("crowd", include_str!("../scenarios/crowd.toml")),
    ("drawn", include_str!("../scenarios/drawn.toml")),
    ("people", include_str!("../scenarios/people.toml")),
    (
        "people-invisible",
        include_str!("../scenarios/people-invisible.toml"),
    ),
    ("general", include_str!("../scenarios/general.toml")),
    ("rooms", include_str!("../scenarios/rooms.toml")),
    ("open", include_str!("../scenarios/open.toml")),
];

/// The built-in scenarios' names, comma-separated.
pub fn builtin_names() -> String {
    BUILTIN.map(|(name, _)| name).join(", ")
}

/// The command lines' help for a scenario argument, built from [`BUILTIN`] so that it names
/// every builtin.
pub fn scenario_help() -> String {
    format!(
        "Builtin scenario ({}) or path to a .toml scenario file. Default: static.",
        builtin_names()
    )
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
    /// Circles `center` at `angular_speed` (rad/s, + = counter-clockwise): the position at time t
    /// is the start position rotated by `angular_speed * t` about `center`.
    Orbit {
        /// Centre of the orbit (m).
        center: [f32; 2],
        /// Angular speed (rad/s, + = counter-clockwise).
        angular_speed: f32,
    },
    /// Moves at constant `speed` along a heading drawn uniformly from [0, 2 pi) at reset and again
    /// after intervals drawn uniformly from `turn_interval`; bounces (mirror reflection) off walls
    /// and other obstacles. Draws come from the environment's seeded generator.
    RandomWalk {
        /// Speed (m/s).
        speed: f32,
        /// Range [min, max] of the time between heading changes (s).
        turn_interval: [f32; 2],
    },
    /// A person walking to goals of their own, drawn uniformly in the room (a new one within
    /// 0.3 m of the last), at up to `speed`, avoiding the others by ORCA (reciprocal velocity
    /// obstacles, `dodgy_2d`): the other people reciprocally, the cylinders, the walls and, when
    /// `sees_robot`, the robot as moving obstacles they alone avoid (docs/SPEC.md section 23).
    Pedestrian {
        /// Preferred walking speed (m/s).
        speed: f32,
        /// Whether they see (and so avoid) the robot; false is CrowdNav's "invisible robot",
        /// the harder test.
        sees_robot: bool,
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

/// Where goals appear (docs/SPEC.md section 4).
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum GoalRule {
    /// ROBOTIS stages 1-3: x and y each drawn uniformly from `grid`; a draw is rejected when it
    /// lies within `clearance` (box: |dx| <= c and |dy| <= c) of an obstacle's start position or of
    /// a point in `avoid`, or within `previous_clearance` (box: |dx| < p and |dy| < p) of the
    /// previous goal. The first goal of an episode is `first`.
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
    /// ROBOTIS stage 4: goals drawn uniformly from a fixed list, never the same index twice
    /// running. The first goal of an episode is `x[first_index], y[first_index]`.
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
/// Serialising it (`toml::to_string`) gives a file that [`Scenario::from_toml_str`] reads back (a
/// drawn one as its name, description, `completion_goals` and `[drawn]` ranges).
#[derive(Clone, Debug, PartialEq)]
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
    /// A world drawn anew each episode from these ranges (`crate::drawn`, docs/SPEC.md section
    /// 23); the fields above are then episode seed 0's world, and `Env::reset` draws each
    /// episode's own. None: the world above, every episode.
    pub drawn: Option<DrawnWorlds>,
    /// The LIDAR the scenario is meant with (`scan = "lds02"` or a table in the file, docs/SPEC.md
    /// section 22). It applies where the caller's `EnvParams::scan` is the paper's default
    /// ([`crate::EnvParams::for_scenario`]): a `--scan` other than `paper` wins. None: the
    /// caller's.
    pub scan: Option<crate::ScanModel>,
    /// The drive the scenario is meant with (`[drive]` in the file), applied likewise where the
    /// caller's `EnvParams::drive` is all off.
    pub drive: Option<crate::DriveModel>,
}

impl Serialize for Scenario {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeStruct;
        let mut out = s.serialize_struct("Scenario", 9)?;
        out.serialize_field("name", &self.name)?;
        out.serialize_field("description", &self.description)?;
        out.serialize_field("completion_goals", &self.completion_goals)?;
        match &self.drawn {
            Some(drawn) => out.serialize_field("drawn", drawn)?,
            None => {
                out.serialize_field("robot", &self.robot)?;
                out.serialize_field("walls", &self.walls)?;
                out.serialize_field("obstacles", &self.obstacles)?;
                out.serialize_field("goals", &self.goals)?;
            }
        }
        if let Some(scan) = &self.scan {
            out.serialize_field("scan", scan)?;
        }
        if let Some(drive) = &self.drive {
            out.serialize_field("drive", drive)?;
        }
        out.end()
    }
}

impl Scenario {
    /// The scenario's name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The axis-aligned box holding every wall and obstacle start position: (min x, min y, max x,
    /// max y).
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

/// Signed distance from `p` to a wall's box (m, negative inside).
pub fn wall_distance(w: &Wall, p: [f32; 2]) -> f32 {
    let (s, c) = w.yaw.sin_cos();
    let (dx, dy) = (p[0] - w.center[0], p[1] - w.center[1]);
    let (qx, qy) = (c * dx + s * dy, -s * dx + c * dy);
    let (ex, ey) = (qx.abs() - 0.5 * w.size[0], qy.abs() - 0.5 * w.size[1]);
    ex.max(0.0).hypot(ey.max(0.0)) + ex.max(ey).min(0.0)
}

/// A range `[min, max]` (inclusive) of counts.
pub type Count = [u32; 2];
/// A range `[min, max]` of a length, speed or time.
pub type Span = [f32; 2];

/// The ranges an episode's world is drawn from, each default with its reason.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DrawnWorlds {
    /// Inner width and depth of the room (m), each drawn from this. Default [3.5, 6]: from the
    /// 3.7 m room of (a) to a little larger than the 5 m of (c).
    pub room: Span,
    /// Static boxes: how many. Default [0, 3].
    pub boxes: Count,
    /// Side lengths of a box (m), each drawn. Default [0.2, 0.8].
    pub box_size: Span,
    /// Static cylinders: how many. Default [0, 4] (the four of (a)).
    pub cylinders: Count,
    /// Radius of every cylinder, static or moving (m). Default [0.1, 0.2] (the builtins' 0.15).
    pub radius: Span,
    /// Orbiting cylinders: how many. Default [0, 2] (the two of (b)).
    pub orbiters: Count,
    /// Radius of an orbit (m). Default [0.4, 1.0].
    pub orbit_radius: Span,
    /// Angular speed of an orbit (rad/s), its sign drawn too. Default [0.1, 0.5] ((b)'s 0.35 and
    /// ROBOTIS stage 3's 0.5 inside).
    pub orbit_speed: Span,
    /// Random-walk cylinders: how many. Default [0, 3].
    pub walkers: Count,
    /// Speed of a walker (m/s). Default [0.05, 0.2] (crowd's 0.1-0.2 and slower).
    pub walker_speed: Span,
    /// Time between a walker's turns (s). Default [2, 10] ((c)'s and crowd's).
    pub turn_interval: Span,
    /// Pedestrians (goal-directed, ORCA; `crate::pedestrians`): how many. Default [0, 0].
    pub pedestrians: Count,
    /// Speed of a pedestrian (m/s). Default [0.25, 0.5]: the `people` builtin's.
    pub pedestrian_speed: Span,
    /// Radius of a pedestrian (m). Default [0.2, 0.2]: the `people` builtin's shoulders.
    pub pedestrian_radius: Span,
    /// Share of worlds whose pedestrians do not see the robot (CrowdNav's invisible robot),
    /// drawn per world. Default 0.
    pub invisible_share: f32,
    /// Least gap between shapes, orbit paths, walls and the robot's start (m). Default 0.3: the
    /// robot (0.21 m across) fits through every gap.
    pub clearance: f32,
    /// Spacing of the goal grid (m). Default 0.2: the builtins' grids.
    pub goal_spacing: f32,
    /// Least distance of a goal from the walls and static shapes, and from an orbit's path (m).
    /// Default 0.35: the builtins' goal clearance.
    pub goal_clearance: f32,
}

impl Default for DrawnWorlds {
    fn default() -> Self {
        Self {
            room: [3.5, 6.0],
            boxes: [0, 3],
            box_size: [0.2, 0.8],
            cylinders: [0, 4],
            radius: [0.1, 0.2],
            orbiters: [0, 2],
            orbit_radius: [0.4, 1.0],
            orbit_speed: [0.1, 0.5],
            walkers: [0, 3],
            walker_speed: [0.05, 0.2],
            turn_interval: [2.0, 10.0],
            pedestrians: [0, 0],
            pedestrian_speed: [0.25, 0.5],
            pedestrian_radius: [0.2, 0.2],
            invisible_share: 0.0,
            clearance: 0.3,
            goal_spacing: 0.2,
            goal_clearance: 0.35,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wall_distance_is_the_boxs_signed_distance() {
        let w = Wall {
            center: [1.0, 0.0],
            size: [2.0, 0.2],
            yaw: core::f32::consts::FRAC_PI_2,
        };
        // The box spans x in [0.9, 1.1], y in [-1, 1].
        assert!((wall_distance(&w, [0.5, 0.0]) - 0.4).abs() < 1e-6);
        assert!((wall_distance(&w, [1.0, 1.5]) - 0.5).abs() < 1e-6);
        assert!((wall_distance(&w, [1.0, 0.0]) + 0.1).abs() < 1e-6);
    }
}
