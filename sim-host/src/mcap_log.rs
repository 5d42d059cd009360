//! A run recorded as an MCAP file with ROS 2's message encoding, the format `ros2 bag record -s
//! mcap` writes (profile `ros2`): each channel's `message_encoding` is `cdr` and its schema is
//! `ros2msg`, named like `sensor_msgs/msg/LaserScan`, whose data is the type's `.msg` text
//! followed by each type it names, once, as a block that opens with a line of 80 `=` and then
//! `MSG: pkg/Name` (rosbag2's `MessageDefinitionCache`). A message is what ROS 2 puts on the wire:
//! the CDR little-endian encapsulation header [`CDR_LE_HEADER`], then the CDR of the serde
//! struct. Log and publish time are the message's simulated stamp (ns). Chunks are uncompressed.
//!
//! Topics: `/tf`, the goal (`/goal_pose`), `/odom`, `/scan` and `/obstacles` each period
//! ([`McapLog::period`], the messages of [`PeriodMessages`]), `/cmd_vel` for each command
//! ([`McapLog::command`]). `/obstacles` is a `visualization_msgs/MarkerArray`: a `DELETEALL`
//! marker (so that a new episode's world replaces the last one's), then a `CUBE` for each wall
//! or box and a `CYLINDER` for each cylinder, where it is in that period, in `odom` (the world
//! frame at the reset), or in `map` when the period's `/tf` has `map` -> `odom`.
//!
//! The `.msg` texts are ROS 2 Humble's (ros2/common_interfaces, ros2/geometry2 and
//! ros2/rcl_interfaces, branch `humble`), field and constant lines as there, comments and blank
//! lines left out. CDR carries no field names, so each text must list the fields of its serde
//! struct (`turtlenav_ros2::msgs`, `turtlenav_ros2::tf`, [`Marker`] here) in their order: the
//! tests check the names and order against the structs.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use byteorder::LittleEndian;
use mcap::records::MessageHeader;
use ros2_client::dds::rustdds::cdr_encoding;
use serde::{Deserialize, Serialize};
use turtlenav_ros2::msgs::{Header, MsgType, Point, Pose, Quaternion, Vector3};
pub use turtlenav_ros2::msgs::{Time, Twist};
use turtlenav_ros2::tf::Planar;

use crate::Env;
use crate::ros2_period::PeriodMessages;
use crate::scenario::Motion;

/// The encapsulation header of CDR little-endian (`CDR_LE`), before every message's bytes.
pub const CDR_LE_HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

/// One `.msg` definition and the types its fields name (in the order they first appear).
#[derive(Debug)]
pub struct MsgDef {
    /// The package (`sensor_msgs`).
    pub package: &'static str,
    /// The type's name (`LaserScan`).
    pub name: &'static str,
    /// The field and constant lines, each ending in a newline.
    pub text: &'static str,
    /// The message types the fields name.
    pub deps: &'static [&'static MsgDef],
}

impl MsgDef {
    /// The schema's name: `pkg/msg/Name`.
    pub fn schema_name(&self) -> String {
        format!("{}/msg/{}", self.package, self.name)
    }

    /// The schema's data: this text, then each type it names, directly or not, once, depth first
    /// (rosbag2's order), each after a line of 80 `=` and `MSG: pkg/Name`.
    pub fn schema_data(&self) -> String {
        let mut out = String::new();
        self.append(&mut out, &mut vec![(self.package, self.name)]);
        out
    }

    fn append(&self, out: &mut String, seen: &mut Vec<(&'static str, &'static str)>) {
        out.push_str(self.text);
        for dep in self.deps {
            if seen.contains(&(dep.package, dep.name)) {
                continue;
            }
            seen.push((dep.package, dep.name));
            out.push('\n');
            out.push_str(&"=".repeat(80));
            out.push_str(&format!("\nMSG: {}/{}\n", dep.package, dep.name));
            dep.append(out, seen);
        }
    }
}

/// The `.msg` definitions of the recorded types and of every type they name.
pub mod msg_defs {
    use super::MsgDef;

    macro_rules! def {
        ($id:ident, $pkg:literal, $name:literal, [$($dep:ident),*], $text:literal) => {
            #[doc = concat!("`", $pkg, "/msg/", $name, "`.")]
            pub const $id: MsgDef = MsgDef {
                package: $pkg,
                name: $name,
                text: $text,
                deps: &[$(&$dep),*],
            };
        };
    }

    def!(
        TIME,
        "builtin_interfaces",
        "Time",
        [],
        "int32 sec\nuint32 nanosec\n"
    );
    def!(
        DURATION,
        "builtin_interfaces",
        "Duration",
        [],
        "int32 sec\nuint32 nanosec\n"
    );
    def!(
        HEADER,
        "std_msgs",
        "Header",
        [TIME],
        "builtin_interfaces/Time stamp\nstring frame_id\n"
    );
    def!(
        COLOR_RGBA,
        "std_msgs",
        "ColorRGBA",
        [],
        "float32 r\nfloat32 g\nfloat32 b\nfloat32 a\n"
    );
    def!(
        VECTOR3,
        "geometry_msgs",
        "Vector3",
        [],
        "float64 x\nfloat64 y\nfloat64 z\n"
    );
    def!(
        POINT,
        "geometry_msgs",
        "Point",
        [],
        "float64 x\nfloat64 y\nfloat64 z\n"
    );
    def!(
        QUATERNION,
        "geometry_msgs",
        "Quaternion",
        [],
        "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n"
    );
    def!(
        POSE,
        "geometry_msgs",
        "Pose",
        [POINT, QUATERNION],
        "Point position\nQuaternion orientation\n"
    );
    def!(
        POSE_STAMPED,
        "geometry_msgs",
        "PoseStamped",
        [HEADER, POSE],
        "std_msgs/Header header\nPose pose\n"
    );
    def!(
        PATH,
        "nav_msgs",
        "Path",
        [HEADER, POSE_STAMPED],
        "std_msgs/Header header\ngeometry_msgs/PoseStamped[] poses\n"
    );
    def!(
        POSE_WITH_COVARIANCE,
        "geometry_msgs",
        "PoseWithCovariance",
        [POSE],
        "Pose pose\nfloat64[36] covariance\n"
    );
    def!(
        TWIST,
        "geometry_msgs",
        "Twist",
        [VECTOR3],
        "Vector3  linear\nVector3  angular\n"
    );
    def!(
        TWIST_WITH_COVARIANCE,
        "geometry_msgs",
        "TwistWithCovariance",
        [TWIST],
        "Twist twist\nfloat64[36] covariance\n"
    );
    def!(
        TRANSFORM,
        "geometry_msgs",
        "Transform",
        [VECTOR3, QUATERNION],
        "Vector3 translation\nQuaternion rotation\n"
    );
    def!(
        TRANSFORM_STAMPED,
        "geometry_msgs",
        "TransformStamped",
        [HEADER, TRANSFORM],
        "std_msgs/Header header\nstring child_frame_id\nTransform transform\n"
    );
    def!(
        TF_MESSAGE,
        "tf2_msgs",
        "TFMessage",
        [TRANSFORM_STAMPED],
        "geometry_msgs/TransformStamped[] transforms\n"
    );
    def!(
        ODOMETRY,
        "nav_msgs",
        "Odometry",
        [HEADER, POSE_WITH_COVARIANCE, TWIST_WITH_COVARIANCE],
        "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/PoseWithCovariance pose\n\
         geometry_msgs/TwistWithCovariance twist\n"
    );
    def!(
        LASER_SCAN,
        "sensor_msgs",
        "LaserScan",
        [HEADER],
        "std_msgs/Header header\nfloat32 angle_min\nfloat32 angle_max\nfloat32 angle_increment\n\
         float32 time_increment\nfloat32 scan_time\nfloat32 range_min\nfloat32 range_max\n\
         float32[] ranges\nfloat32[] intensities\n"
    );
    def!(
        COMPRESSED_IMAGE,
        "sensor_msgs",
        "CompressedImage",
        [HEADER],
        "std_msgs/Header header\nstring format\nuint8[] data\n"
    );
    def!(
        UV_COORDINATE,
        "visualization_msgs",
        "UVCoordinate",
        [],
        "float32 u\nfloat32 v\n"
    );
    def!(
        MESH_FILE,
        "visualization_msgs",
        "MeshFile",
        [],
        "string filename\nuint8[] data\n"
    );
    def!(
        MARKER,
        "visualization_msgs",
        "Marker",
        [
            HEADER,
            POSE,
            VECTOR3,
            COLOR_RGBA,
            DURATION,
            POINT,
            COMPRESSED_IMAGE,
            UV_COORDINATE,
            MESH_FILE
        ],
        "int32 ARROW=0\nint32 CUBE=1\nint32 SPHERE=2\nint32 CYLINDER=3\nint32 LINE_STRIP=4\n\
         int32 LINE_LIST=5\nint32 CUBE_LIST=6\nint32 SPHERE_LIST=7\nint32 POINTS=8\n\
         int32 TEXT_VIEW_FACING=9\nint32 MESH_RESOURCE=10\nint32 TRIANGLE_LIST=11\n\
         int32 ADD=0\nint32 MODIFY=0\nint32 DELETE=2\nint32 DELETEALL=3\n\
         std_msgs/Header header\nstring ns\nint32 id\nint32 type\nint32 action\n\
         geometry_msgs/Pose pose\ngeometry_msgs/Vector3 scale\nstd_msgs/ColorRGBA color\n\
         builtin_interfaces/Duration lifetime\nbool frame_locked\ngeometry_msgs/Point[] points\n\
         std_msgs/ColorRGBA[] colors\nstring texture_resource\n\
         sensor_msgs/CompressedImage texture\nUVCoordinate[] uv_coordinates\nstring text\n\
         string mesh_resource\nMeshFile mesh_file\nbool mesh_use_embedded_materials\n"
    );
    def!(
        MARKER_ARRAY,
        "visualization_msgs",
        "MarkerArray",
        [MARKER],
        "Marker[] markers\n"
    );
}

/// `std_msgs/msg/ColorRGBA`: each in 0..=1.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ColorRgba {
    /// Red.
    pub r: f32,
    /// Green.
    pub g: f32,
    /// Blue.
    pub b: f32,
    /// Opacity.
    pub a: f32,
}

/// `builtin_interfaces/msg/Duration`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Duration {
    /// Seconds.
    pub sec: i32,
    /// Nanoseconds within the second.
    pub nanosec: u32,
}

/// `sensor_msgs/msg/CompressedImage` (a marker's texture; empty here).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct CompressedImage {
    /// Stamp and frame.
    pub header: Header,
    /// `jpeg`, `png` or `tiff`.
    pub format: String,
    /// The compressed image.
    pub data: Vec<u8>,
}

/// `visualization_msgs/msg/UVCoordinate`: a vertex's place in a texture, each in 0..=1.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct UvCoordinate {
    /// Across.
    pub u: f32,
    /// Down.
    pub v: f32,
}

/// `visualization_msgs/msg/MeshFile`: a mesh sent in the message (empty here).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MeshFile {
    /// The file's name (its extension picks the parser).
    pub filename: String,
    /// The file's bytes.
    pub data: Vec<u8>,
}

/// `visualization_msgs/msg/Marker` (ROS 2 Humble's layout).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Marker {
    /// Stamp and frame.
    pub header: Header,
    /// Namespace: with `id`, the marker's name.
    pub ns: String,
    /// Id within the namespace.
    pub id: i32,
    /// The shape ([`Marker::CUBE`], [`Marker::CYLINDER`], ...).
    pub r#type: i32,
    /// [`Marker::ADD`] or [`Marker::DELETEALL`].
    pub action: i32,
    /// The shape's centre and orientation in the frame.
    pub pose: Pose,
    /// Size along x, y, z (m; a cylinder's x and y are its diameter).
    pub scale: Vector3,
    /// Colour.
    pub color: ColorRgba,
    /// How long it lasts (0: until replaced or deleted).
    pub lifetime: Duration,
    /// Whether it moves with its frame.
    pub frame_locked: bool,
    /// Points (line and point markers).
    pub points: Vec<Point>,
    /// One colour a point, or none.
    pub colors: Vec<ColorRgba>,
    /// A texture's URI.
    pub texture_resource: String,
    /// An embedded texture.
    pub texture: CompressedImage,
    /// Each vertex's place in the texture.
    pub uv_coordinates: Vec<UvCoordinate>,
    /// Text (text markers).
    pub text: String,
    /// A mesh's URI.
    pub mesh_resource: String,
    /// An embedded mesh.
    pub mesh_file: MeshFile,
    /// Whether the mesh's own materials are used.
    pub mesh_use_embedded_materials: bool,
}

impl Marker {
    /// A box.
    pub const CUBE: i32 = 1;
    /// A cylinder along z.
    pub const CYLINDER: i32 = 3;
    /// Add, or replace the marker of the same namespace and id.
    pub const ADD: i32 = 0;
    /// Delete every marker.
    pub const DELETEALL: i32 = 3;
}

impl MsgType for Marker {
    const PACKAGE: &'static str = "visualization_msgs";
    const NAME: &'static str = "Marker";
}

/// `visualization_msgs/msg/MarkerArray`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MarkerArray {
    /// The markers, in order.
    pub markers: Vec<Marker>,
}

impl MsgType for MarkerArray {
    const PACKAGE: &'static str = "visualization_msgs";
    const NAME: &'static str = "MarkerArray";
}

/// Height of the obstacles' markers (m): for the picture only, the world is planar.
pub const OBSTACLE_HEIGHT: f64 = 0.25;

/// The topic of the obstacles' markers.
pub const OBSTACLES_TOPIC: &str = "/obstacles";

/// The topic of the transforms.
pub const TF_TOPIC: &str = "/tf";

/// The topics of a recording that `sim-host ros2-robot` lets one rename ([`Topics::default`]:
/// its defaults); `/tf` and [`OBSTACLES_TOPIC`] are fixed.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Topics {
    /// The scans (`/scan`).
    pub scan: String,
    /// The odometry (`/odom`).
    pub odom: String,
    /// The goal (`/goal_pose`).
    pub goal: String,
    /// The commands (`/cmd_vel`).
    pub cmd_vel: String,
    /// The paths given to the controller (Nav2's planner publishes them on `/plan`), when there
    /// are any: a channel only then.
    pub plan: Option<String>,
}

impl Default for Topics {
    fn default() -> Self {
        Self {
            scan: "/scan".into(),
            odom: "/odom".into(),
            goal: "/goal_pose".into(),
            cmd_vel: "/cmd_vel".into(),
            plan: None,
        }
    }
}

/// Why a recording could not be written; each names the file.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum McapLogError {
    /// The file could not be created or flushed.
    #[error("{path}: cannot write the MCAP file: {source}")]
    Io {
        /// The file.
        path: String,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
    /// The MCAP writer failed (its records could not be written).
    #[error("{path}: cannot write the MCAP file: {source}")]
    Mcap {
        /// The file.
        path: String,
        /// The cause.
        #[source]
        source: mcap::McapError,
    },
    /// A message could not be encoded as CDR.
    #[error("{path}: cannot encode a message of {topic} as CDR: {reason}")]
    Encode {
        /// The file.
        path: String,
        /// The message's topic.
        topic: String,
        /// The encoder's message.
        reason: String,
    },
}

/// `message` as ROS 2 puts it on the wire: [`CDR_LE_HEADER`], then its CDR little-endian.
pub fn cdr_bytes<T: Serialize>(message: &T) -> Result<Vec<u8>, cdr_encoding::Error> {
    let body = cdr_encoding::to_vec::<_, LittleEndian>(message)?;
    let mut bytes = Vec::with_capacity(CDR_LE_HEADER.len() + body.len());
    bytes.extend_from_slice(&CDR_LE_HEADER);
    bytes.extend_from_slice(&body);
    Ok(bytes)
}

/// A stamp in nanoseconds (a negative one as 0).
pub fn stamp_ns(stamp: Time) -> u64 {
    u64::try_from(stamp.sec).unwrap_or(0) * 1_000_000_000 + u64::from(stamp.nanosec)
}

/// The channels: indices into `McapLog::channels`, in the order `create_with_topics` adds them.
#[derive(Clone, Copy)]
enum Ch {
    Tf,
    Goal,
    Odom,
    Scan,
    Obstacles,
    CmdVel,
    /// Last: there only with [`Topics::plan`].
    Plan,
}

/// One channel: its id, topic and the next sequence number.
struct Channel {
    id: u16,
    topic: String,
    sequence: u32,
}

/// An MCAP recording being written.
pub struct McapLog {
    path: PathBuf,
    writer: mcap::Writer<BufWriter<File>>,
    channels: Vec<Channel>,
}

impl McapLog {
    /// Creates (truncates) the recording at `path`, with [`Topics::default`].
    pub fn create(path: &Path) -> Result<Self, McapLogError> {
        Self::create_with_topics(path, &Topics::default())
    }

    /// Creates (truncates) the recording at `path`: the header, then each channel and its schema.
    pub fn create_with_topics(path: &Path, topics: &Topics) -> Result<Self, McapLogError> {
        let shown = path.display().to_string();
        let file = File::create(path).map_err(|source| McapLogError::Io {
            path: shown.clone(),
            source,
        })?;
        let mcap_err = |source| McapLogError::Mcap {
            path: shown.clone(),
            source,
        };
        let options = mcap::WriteOptions::new().compression(None).profile("ros2");
        let mut writer = options.create(BufWriter::new(file)).map_err(mcap_err)?;
        use msg_defs::{LASER_SCAN, MARKER_ARRAY, ODOMETRY, PATH, POSE_STAMPED, TF_MESSAGE, TWIST};
        // In `Ch`'s order.
        let channels = [
            (TF_TOPIC, &TF_MESSAGE),
            (topics.goal.as_str(), &POSE_STAMPED),
            (topics.odom.as_str(), &ODOMETRY),
            (topics.scan.as_str(), &LASER_SCAN),
            (OBSTACLES_TOPIC, &MARKER_ARRAY),
            (topics.cmd_vel.as_str(), &TWIST),
        ]
        .into_iter()
        .chain(topics.plan.as_deref().map(|plan| (plan, &PATH)));
        let mut added = Vec::new();
        for (topic, def) in channels {
            let data = def.schema_data();
            let schema = writer
                .add_schema(&def.schema_name(), "ros2msg", data.as_bytes())
                .map_err(mcap_err)?;
            let id = writer
                .add_channel(schema, topic, "cdr", &BTreeMap::new())
                .map_err(mcap_err)?;
            added.push(Channel {
                id,
                topic: topic.to_owned(),
                sequence: 0,
            });
        }
        Ok(Self {
            path: path.to_owned(),
            writer,
            channels: added,
        })
    }

    /// Writes one period: its transforms (`/tf`), goal, odometry and scan, then the obstacles of
    /// `env`'s world as markers (stamped like the odometry), each logged at its stamp.
    pub fn period(&mut self, env: &Env, messages: &PeriodMessages) -> Result<(), McapLogError> {
        for transform in &messages.transforms {
            let stamp = transform
                .transforms
                .first()
                .map_or(messages.odometry.header.stamp, |t| t.header.stamp);
            self.write(Ch::Tf, stamp, transform)?;
        }
        self.write(Ch::Goal, messages.goal.header.stamp, &messages.goal)?;
        let stamp = messages.odometry.header.stamp;
        self.write(Ch::Odom, stamp, &messages.odometry)?;
        self.write(Ch::Scan, messages.scan.header.stamp, &messages.scan)?;
        let markers = obstacle_markers(env, messages);
        self.write(Ch::Obstacles, stamp, &markers)
    }

    /// Writes a path given to the controller (the [`Topics::plan`] channel; nothing without it).
    pub fn plan(&mut self, path: &turtlenav_ros2::msgs::Path) -> Result<(), McapLogError> {
        if self.channels.len() <= Ch::Plan as usize {
            return Ok(());
        }
        self.write(Ch::Plan, path.header.stamp, path)
    }

    /// Writes the command `twist` answering the period stamped `stamp` (`/cmd_vel`).
    pub fn command(&mut self, twist: &Twist, stamp: Time) -> Result<(), McapLogError> {
        self.write(Ch::CmdVel, stamp, twist)
    }

    /// Writes the summary (index, statistics) and flushes the file.
    pub fn finish(mut self) -> Result<(), McapLogError> {
        let path = self.path.display().to_string();
        self.writer.finish().map_err(|source| McapLogError::Mcap {
            path: path.clone(),
            source,
        })?;
        self.writer
            .into_inner()
            .into_inner()
            .map_err(|e| McapLogError::Io {
                path,
                source: e.into_error(),
            })?;
        Ok(())
    }

    fn write<T: Serialize>(
        &mut self,
        ch: Ch,
        stamp: Time,
        message: &T,
    ) -> Result<(), McapLogError> {
        let path = || self.path.display().to_string();
        let channel = &mut self.channels[ch as usize];
        let data = cdr_bytes(message).map_err(|e| McapLogError::Encode {
            path: path(),
            topic: channel.topic.clone(),
            reason: e.to_string(),
        })?;
        let ns = stamp_ns(stamp);
        let header = MessageHeader {
            channel_id: channel.id,
            sequence: channel.sequence,
            log_time: ns,
            publish_time: ns,
        };
        channel.sequence = channel.sequence.wrapping_add(1);
        self.writer
            .write_to_known_channel(&header, &data)
            .map_err(|source| McapLogError::Mcap {
                path: path(),
                source,
            })
    }
}

/// The frame the period's world is shown in and the odometry frame's pose in it: `map` when
/// there is one, else `odom` itself.
fn world_frame(messages: &PeriodMessages) -> (&'static str, Planar) {
    match messages.odom_in_map {
        Some(odom) => ("map", odom),
        None => ("odom", Planar::IDENTITY),
    }
}

/// The colour of a cylinder that moves by `motion`.
fn obstacle_color(motion: Option<&Motion>) -> ColorRgba {
    let (r, g, b) = match motion {
        None | Some(Motion::Static) => (0.35, 0.35, 0.45),
        Some(Motion::Orbit { .. }) => (0.85, 0.45, 0.1),
        Some(Motion::RandomWalk { .. }) => (0.8, 0.2, 0.2),
        Some(Motion::Pedestrian { .. }) => (0.2, 0.6, 0.3),
    };
    ColorRgba { r, g, b, a: 1.0 }
}

/// The world's walls, boxes and cylinders as they are now, as markers (a `DELETEALL` first).
fn obstacle_markers(env: &Env, messages: &PeriodMessages) -> MarkerArray {
    let (frame, odom) = world_frame(messages);
    let header = Header {
        stamp: messages.odometry.header.stamp,
        frame_id: frame.into(),
    };
    let marker =
        |ns: &str, id: usize, kind: i32, at: Planar, scale: Vector3, color: ColorRgba| Marker {
            header: header.clone(),
            ns: ns.into(),
            id: i32::try_from(id).unwrap_or(i32::MAX),
            r#type: kind,
            action: Marker::ADD,
            pose: Pose {
                position: Point {
                    x: at.x,
                    y: at.y,
                    z: 0.5 * OBSTACLE_HEIGHT,
                },
                orientation: Quaternion::from_yaw(at.yaw),
            },
            scale,
            color,
            ..Marker::default()
        };
    let mut markers = vec![Marker {
        header: header.clone(),
        action: Marker::DELETEALL,
        ..Marker::default()
    }];
    let planar = |x: f32, y: f32, yaw: f32| {
        let pose = Planar {
            x: f64::from(x),
            y: f64::from(y),
            yaw: f64::from(yaw),
        };
        odom.then(&pose)
    };
    let scenario = env.world_scenario();
    let grey = ColorRgba {
        r: 0.55,
        g: 0.55,
        b: 0.55,
        a: 1.0,
    };
    for (i, w) in scenario.walls.iter().enumerate() {
        let at = planar(w.center[0], w.center[1], w.yaw);
        let (x, y, z) = (f64::from(w.size[0]), f64::from(w.size[1]), OBSTACLE_HEIGHT);
        markers.push(marker(
            "walls",
            i,
            Marker::CUBE,
            at,
            Vector3 { x, y, z },
            grey,
        ));
    }
    let world = env.world();
    for i in 0..world.n_obstacles() {
        let [x, y] = world.obstacle_position(i);
        let d = 2.0 * f64::from(world.obstacle_radius(i));
        let scale = Vector3 {
            x: d,
            y: d,
            z: OBSTACLE_HEIGHT,
        };
        let color = obstacle_color(scenario.obstacles.get(i).map(|o| &o.motion));
        let at = planar(x, y, 0.0);
        markers.push(marker("obstacles", i, Marker::CYLINDER, at, scale, color));
    }
    MarkerArray { markers }
}

#[cfg(test)]
mod tests {
    use super::msg_defs::*;
    use super::*;
    use crate::{EnvParams, Observation, ScanModel, load_scenario};
    use turtlenav_ros2::msgs::{
        LaserScan, Odometry, PoseStamped, PoseWithCovariance, Transform, TransformStamped,
        TwistWithCovariance,
    };
    use turtlenav_ros2::tf::TfMessage;

    type Le = LittleEndian;

    /// The top-level field names of a value, in serialisation order (through JSON, whose object
    /// keys keep the order serde writes them in).
    fn field_names<T: Serialize>(value: &T) -> Vec<String> {
        struct Keys(Vec<String>);
        impl<'de> Deserialize<'de> for Keys {
            fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
                struct V;
                impl<'de> serde::de::Visitor<'de> for V {
                    type Value = Keys;
                    fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                        f.write_str("an object")
                    }
                    fn visit_map<A: serde::de::MapAccess<'de>>(
                        self,
                        mut map: A,
                    ) -> Result<Keys, A::Error> {
                        let mut keys = Vec::new();
                        while let Some(k) = map.next_key::<String>()? {
                            map.next_value::<serde::de::IgnoredAny>()?;
                            keys.push(k);
                        }
                        Ok(Keys(keys))
                    }
                }
                d.deserialize_map(V)
            }
        }
        let json = serde_json::to_string(value).unwrap();
        serde_json::from_str::<Keys>(&json).unwrap().0
    }

    /// The field names of a `.msg` text (constants, `TYPE NAME=VALUE`, left out).
    fn msg_fields(def: &MsgDef) -> Vec<String> {
        def.text
            .lines()
            .filter(|l| !l.contains('='))
            .map(|l| l.split_whitespace().nth(1).unwrap().to_owned())
            .collect()
    }

    #[test]
    fn each_definition_lists_its_structs_fields_in_order() {
        let cases: Vec<(&MsgDef, Vec<String>)> = vec![
            (&TIME, field_names(&Time::default())),
            (&DURATION, field_names(&Duration::default())),
            (&HEADER, field_names(&Header::default())),
            (&COLOR_RGBA, field_names(&ColorRgba::default())),
            (&VECTOR3, field_names(&Vector3::default())),
            (&POINT, field_names(&Point::default())),
            (&QUATERNION, field_names(&Quaternion::default())),
            (&POSE, field_names(&Pose::default())),
            (&POSE_STAMPED, field_names(&PoseStamped::default())),
            (&PATH, field_names(&turtlenav_ros2::msgs::Path::default())),
            (
                &POSE_WITH_COVARIANCE,
                field_names(&PoseWithCovariance::default()),
            ),
            (&TWIST, field_names(&Twist::default())),
            (
                &TWIST_WITH_COVARIANCE,
                field_names(&TwistWithCovariance::default()),
            ),
            (&TRANSFORM, field_names(&Transform::default())),
            (
                &TRANSFORM_STAMPED,
                field_names(&TransformStamped::default()),
            ),
            (&TF_MESSAGE, field_names(&TfMessage::default())),
            (&ODOMETRY, field_names(&Odometry::default())),
            (&LASER_SCAN, field_names(&LaserScan::default())),
            (&COMPRESSED_IMAGE, field_names(&CompressedImage::default())),
            (&UV_COORDINATE, field_names(&UvCoordinate::default())),
            (&MESH_FILE, field_names(&MeshFile::default())),
            (&MARKER, field_names(&Marker::default())),
            (&MARKER_ARRAY, field_names(&MarkerArray::default())),
        ];
        for (def, fields) in cases {
            assert_eq!(msg_fields(def), fields, "{}", def.schema_name());
        }
        // The names the DDS side gives the recorded types.
        for (def, (package, name)) in [
            (&LASER_SCAN, (LaserScan::PACKAGE, LaserScan::NAME)),
            (&ODOMETRY, (Odometry::PACKAGE, Odometry::NAME)),
            (&POSE_STAMPED, (PoseStamped::PACKAGE, PoseStamped::NAME)),
            (
                &PATH,
                (
                    turtlenav_ros2::msgs::Path::PACKAGE,
                    turtlenav_ros2::msgs::Path::NAME,
                ),
            ),
            (&TWIST, (Twist::PACKAGE, Twist::NAME)),
            (&TF_MESSAGE, (TfMessage::PACKAGE, TfMessage::NAME)),
            (&MARKER_ARRAY, (MarkerArray::PACKAGE, MarkerArray::NAME)),
        ] {
            assert_eq!((def.package, def.name), (package, name));
        }
    }

    #[test]
    fn schema_data_is_the_text_then_each_dependency_once() {
        let rule = "=".repeat(80);
        let data = ODOMETRY.schema_data();
        assert!(data.starts_with(ODOMETRY.text));
        let blocks: Vec<&str> = data.split(&format!("\n{rule}\n")).collect();
        let names: Vec<&str> = blocks[1..]
            .iter()
            .map(|b| b.lines().next().unwrap())
            .collect();
        assert_eq!(
            names,
            [
                "MSG: std_msgs/Header",
                "MSG: builtin_interfaces/Time",
                "MSG: geometry_msgs/PoseWithCovariance",
                "MSG: geometry_msgs/Pose",
                "MSG: geometry_msgs/Point",
                "MSG: geometry_msgs/Quaternion",
                "MSG: geometry_msgs/TwistWithCovariance",
                "MSG: geometry_msgs/Twist",
                "MSG: geometry_msgs/Vector3",
            ]
        );
        assert_eq!(
            blocks[2],
            format!("MSG: builtin_interfaces/Time\n{}", TIME.text)
        );
        assert_eq!(LASER_SCAN.schema_name(), "sensor_msgs/msg/LaserScan");
        assert_eq!(MARKER_ARRAY.schema_data().matches("MSG: ").count(), 12);
    }

    fn lds01_env() -> (Env, Observation) {
        let params = EnvParams {
            scan: ScanModel::LDS01,
            ..EnvParams::default()
        };
        let mut env = Env::new(load_scenario("static").unwrap(), params);
        let obs = env.reset(7);
        (env, obs)
    }

    fn temp_file(name: &str) -> PathBuf {
        std::env::temp_dir().join(format!("sim-host-{}-{name}.mcap", std::process::id()))
    }

    fn decode<'de, T: Deserialize<'de>>(data: &'de [u8]) -> T {
        assert_eq!(data[..4], CDR_LE_HEADER);
        cdr_encoding::from_bytes::<T, Le>(&data[4..]).unwrap().0
    }

    #[test]
    fn a_recording_reads_back_with_the_mcap_reader() {
        let (mut env, obs) = lds01_env();
        let path = temp_file("read-back");
        let mut log = McapLog::create(&path).unwrap();
        let first = PeriodMessages::of(&env, &obs, Time::from_seconds(0.2), None);
        log.period(&env, &first).unwrap();
        let twist = Twist::planar(0.15, 0.75);
        log.command(&twist, first.odometry.header.stamp).unwrap();
        let next = env.step(1).obs;
        let second = PeriodMessages::of(&env, &next, Time::from_seconds(0.4), None);
        log.period(&env, &second).unwrap();
        log.finish().unwrap();
        let bytes = std::fs::read(&path).unwrap();
        std::fs::remove_file(&path).unwrap();

        let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
        let mut channels: Vec<_> = summary.channels.values().collect();
        channels.sort_by_key(|c| c.id);
        let expected = [
            ("/tf", "tf2_msgs/msg/TFMessage", 2),
            ("/goal_pose", "geometry_msgs/msg/PoseStamped", 2),
            ("/odom", "nav_msgs/msg/Odometry", 2),
            ("/scan", "sensor_msgs/msg/LaserScan", 2),
            ("/obstacles", "visualization_msgs/msg/MarkerArray", 2),
            ("/cmd_vel", "geometry_msgs/msg/Twist", 1),
        ];
        let counts = &summary.stats.as_ref().unwrap().channel_message_counts;
        assert_eq!(channels.len(), expected.len());
        for (c, (topic, schema, count)) in channels.iter().zip(expected) {
            let s = c.schema.as_ref().unwrap();
            assert_eq!(
                (c.topic.as_str(), c.message_encoding.as_str()),
                (topic, "cdr")
            );
            assert_eq!((s.name.as_str(), s.encoding.as_str()), (schema, "ros2msg"));
            assert_eq!(counts[&c.id], count, "{topic}");
        }

        let messages: Vec<_> = mcap::MessageStream::new(&bytes)
            .unwrap()
            .map(Result::unwrap)
            .collect();
        let on = |topic: &'static str| messages.iter().filter(move |m| m.channel.topic == topic);
        let scans: Vec<LaserScan> = on("/scan").map(|m| decode(&m.data)).collect();
        assert_eq!(scans, [first.scan.clone(), second.scan.clone()]);
        assert_eq!(scans[0].ranges.len(), 360);
        let odom: Vec<Odometry> = on("/odom").map(|m| decode(&m.data)).collect();
        assert_eq!(odom, [first.odometry.clone(), second.odometry.clone()]);
        let tf: TfMessage = decode(&on("/tf").next().unwrap().data);
        assert_eq!(tf, first.transforms[0]);
        let goal: PoseStamped = decode(&on("/goal_pose").next().unwrap().data);
        assert_eq!(goal, first.goal);
        let cmd: Twist = decode(&on("/cmd_vel").next().unwrap().data);
        assert_eq!(cmd, twist);
        let times: Vec<(u64, u64)> = on("/odom").map(|m| (m.log_time, m.publish_time)).collect();
        assert_eq!(
            times,
            [(200_000_000, 200_000_000), (400_000_000, 400_000_000)]
        );
        let sequences: Vec<u32> = on("/scan").map(|m| m.sequence).collect();
        assert_eq!(sequences, [0, 1]);
    }

    #[test]
    fn obstacles_are_markers_where_the_world_has_them() {
        let (env, obs) = lds01_env();
        let messages = PeriodMessages::of(&env, &obs, Time::from_seconds(1.0), None);
        let array = obstacle_markers(&env, &messages);
        let scenario = env.world_scenario();
        let (walls, cylinders) = (scenario.walls.len(), env.world().n_obstacles());
        assert!(walls > 0 && cylinders > 0);
        assert_eq!(array.markers.len(), 1 + walls + cylinders);
        assert_eq!(array.markers[0].action, Marker::DELETEALL);
        let cylinder = &array.markers[1 + walls];
        assert_eq!(
            (cylinder.r#type, cylinder.action),
            (Marker::CYLINDER, Marker::ADD)
        );
        let [x, y] = env.world().obstacle_position(0);
        assert_eq!(cylinder.pose.position.x, f64::from(x));
        assert_eq!(cylinder.pose.position.y, f64::from(y));
        let d = 2.0 * f64::from(env.world().obstacle_radius(0));
        assert_eq!((cylinder.scale.x, cylinder.scale.y), (d, d));
        let wall = &array.markers[1];
        assert_eq!(wall.r#type, Marker::CUBE);
        assert_eq!(wall.scale.x, f64::from(scenario.walls[0].size[0]));
        assert!(array.markers.iter().all(|m| m.header.frame_id == "odom"));
        // The bytes decode to the markers (every Marker field, the empty texture and mesh too).
        assert_eq!(decode::<MarkerArray>(&cdr_bytes(&array).unwrap()), array);

        // With a map, the markers are in `map`, carried by `map` -> `odom`.
        let odom = Planar {
            x: 1.0,
            y: -2.0,
            yaw: 0.5,
        };
        let in_map = PeriodMessages::of(&env, &obs, Time::from_seconds(1.0), Some(odom));
        let array = obstacle_markers(&env, &in_map);
        let cylinder = &array.markers[1 + walls];
        assert!(array.markers.iter().all(|m| m.header.frame_id == "map"));
        let (mx, my) = odom.apply((f64::from(x), f64::from(y)));
        assert!((cylinder.pose.position.x - mx).abs() < 1e-9);
        assert!((cylinder.pose.position.y - my).abs() < 1e-9);
    }

    #[test]
    fn a_file_that_cannot_be_created_is_named() {
        let path = Path::new("/nonexistent-dir/run.mcap");
        let e = McapLog::create(path).err().unwrap();
        assert!(
            e.to_string().starts_with("/nonexistent-dir/run.mcap: "),
            "{e}"
        );
    }
}
