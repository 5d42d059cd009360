//! The frames the node takes goals in: the planar transforms of `/tf` and `/tf_static`
//! (`tf2_msgs/TFMessage`), held as a tree of the latest transform of each child frame, and a goal
//! in any frame the tree connects to the odometry frame carried into it (`map` -> `odom` from AMCL
//! or SLAM Toolbox, the goal from RViz's "2D Goal Pose" in `map`).
//!
//! Only the latest transform of each edge is kept: a goal is carried into the odometry frame at
//! every decision with the transforms of that moment, so a localisation update (a new `map` ->
//! `odom`) moves the goal where it belongs. A dynamic transform counts until it is
//! `max_age` seconds old ([`FrameTree::new`]; by arrival); a static one never expires. Planar: a
//! transform's z, roll and pitch are dropped (a TurtleBot3's frames differ in height only).

use std::collections::HashMap;

use crate::msgs::{Header, MsgType, Quaternion, TransformStamped, Vector3};

/// A planar rigid transform: a pose `(x, y, yaw)` of a child frame in its parent.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Planar {
    /// x (m).
    pub x: f64,
    /// y (m).
    pub y: f64,
    /// Heading (rad).
    pub yaw: f64,
}

impl Planar {
    /// No motion.
    pub const IDENTITY: Self = Self {
        x: 0.0,
        y: 0.0,
        yaw: 0.0,
    };

    /// The point `(x, y)` of this frame, in the parent's.
    pub fn apply(&self, (x, y): (f64, f64)) -> (f64, f64) {
        let (s, c) = self.yaw.sin_cos();
        (self.x + c * x - s * y, self.y + s * x + c * y)
    }

    /// `self` after `child` (`child` given in `self`'s frame): the child's pose in the parent.
    pub fn then(&self, child: &Self) -> Self {
        let (x, y) = self.apply((child.x, child.y));
        Self {
            x,
            y,
            yaw: self.yaw + child.yaw,
        }
    }

    /// The parent's pose in this frame.
    pub fn inverse(&self) -> Self {
        let (s, c) = self.yaw.sin_cos();
        Self {
            x: -(c * self.x + s * self.y),
            y: s * self.x - c * self.y,
            yaw: -self.yaw,
        }
    }

    /// The planar part of a ROS transform.
    pub fn of(translation: &Vector3, rotation: &Quaternion) -> Self {
        Self {
            x: translation.x,
            y: translation.y,
            yaw: rotation.yaw(),
        }
    }

    fn is_finite(&self) -> bool {
        self.x.is_finite() && self.y.is_finite() && self.yaw.is_finite()
    }
}

/// `tf2_msgs/msg/TFMessage`: the payload of `/tf` and `/tf_static`.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TfMessage {
    /// The transforms.
    pub transforms: Vec<TransformStamped>,
}

impl MsgType for TfMessage {
    const PACKAGE: &'static str = "tf2_msgs";
    const NAME: &'static str = "TFMessage";
}

impl TfMessage {
    /// One transform: `child`'s pose `pose` in `parent`, stamped `header.stamp`.
    pub fn one(header: Header, child: &str, pose: Planar) -> Self {
        Self {
            transforms: vec![TransformStamped {
                header,
                child_frame_id: child.to_owned(),
                transform: crate::msgs::Transform {
                    translation: Vector3 {
                        x: pose.x,
                        y: pose.y,
                        z: 0.0,
                    },
                    rotation: Quaternion::from_yaw(pose.yaw),
                },
            }],
        }
    }
}

/// Why a frame could not be carried into another.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum TfError {
    /// No transform names the frame (as child or parent).
    #[error("no transform names frame `{0}` (is /tf published?)")]
    UnknownFrame(String),
    /// The frames are in trees that no transform joins.
    #[error("frames `{from}` and `{to}` are not connected by /tf")]
    NotConnected {
        /// The goal's frame.
        from: String,
        /// The odometry frame.
        to: String,
    },
    /// The transforms above a frame name each other in a circle (bad data).
    #[error("the transforms above frame `{0}` form a cycle")]
    Cycle(String),
    /// A dynamic transform on the way is too old.
    #[error("transform {parent} -> {child} is {age:.2} s old (limit {limit:.2} s)")]
    Stale {
        /// Its parent frame.
        parent: String,
        /// Its child frame.
        child: String,
        /// Seconds since it arrived.
        age: f64,
        /// The limit.
        limit: f64,
    },
}

/// The latest transform of each child frame.
#[derive(Clone, Debug)]
pub struct FrameTree {
    /// Child frame -> (parent, pose in the parent, arrival time in s, static).
    edges: HashMap<String, (String, Planar, f64, bool)>,
    /// Seconds a dynamic transform counts after it arrived.
    max_age: f64,
}

/// A frame id as tf2 keys it: without a leading slash (ROS 1 style ids still arrive).
fn key(frame: &str) -> &str {
    frame.strip_prefix('/').unwrap_or(frame)
}

impl FrameTree {
    /// An empty tree whose dynamic transforms count for `max_age` seconds.
    pub fn new(max_age: f64) -> Self {
        Self {
            edges: HashMap::new(),
            max_age,
        }
    }

    /// Takes the transforms of a `/tf` (`is_static` false) or `/tf_static` message arrived at
    /// `now` (s); returns how many were refused (non-finite, or a frame its own parent).
    pub fn insert(&mut self, message: &TfMessage, is_static: bool, now: f64) -> usize {
        let mut refused = 0;
        for t in &message.transforms {
            let (parent, child) = (key(&t.header.frame_id), key(&t.child_frame_id));
            let pose = Planar::of(&t.transform.translation, &t.transform.rotation);
            if parent.is_empty() || child.is_empty() || parent == child || !pose.is_finite() {
                refused += 1;
                continue;
            }
            self.edges
                .insert(child.to_owned(), (parent.to_owned(), pose, now, is_static));
        }
        refused
    }

    /// The chain from `frame` up to its root: each frame on the way with its edge to its parent
    /// (pose in the parent, and the error the edge would give if used: stale).
    fn chain(
        &self,
        frame: &str,
        now: f64,
    ) -> Result<Vec<(String, Planar, Option<TfError>)>, TfError> {
        let mut out = Vec::new();
        let mut at = frame.to_owned();
        while let Some((parent, edge, arrived, is_static)) = self.edges.get(&at) {
            if out.len() > self.edges.len() {
                return Err(TfError::Cycle(frame.to_owned()));
            }
            let age = now - arrived;
            let stale = (!is_static && age > self.max_age).then(|| TfError::Stale {
                parent: parent.clone(),
                child: at.clone(),
                age,
                limit: self.max_age,
            });
            out.push((at, *edge, stale));
            at = parent.clone();
        }
        out.push((at, Planar::IDENTITY, None));
        Ok(out)
    }

    fn knows(&self, frame: &str) -> bool {
        self.edges.contains_key(frame) || self.edges.values().any(|(p, ..)| p == frame)
    }

    /// The pose of frame `from` in frame `to` at `now` (s): the transform that carries a point
    /// given in `from` into `to`. Only the edges below the two frames' nearest common ancestor
    /// are used, so only their age counts.
    pub fn lookup(&self, to: &str, from: &str, now: f64) -> Result<Planar, TfError> {
        let (to, from) = (key(to), key(from));
        if to == from {
            return Ok(Planar::IDENTITY);
        }
        for frame in [from, to] {
            if !self.knows(frame) {
                return Err(TfError::UnknownFrame(frame.to_owned()));
            }
        }
        let (up_from, up_to) = (self.chain(from, now)?, self.chain(to, now)?);
        let Some((i, j)) = up_from
            .iter()
            .enumerate()
            .find_map(|(i, (f, ..))| up_to.iter().position(|(t, ..)| t == f).map(|j| (i, j)))
        else {
            return Err(TfError::NotConnected {
                from: from.to_owned(),
                to: to.to_owned(),
            });
        };
        // Each side's pose in the common ancestor, from the edges below it.
        let in_ancestor = |up: &[(String, Planar, Option<TfError>)]| -> Result<Planar, TfError> {
            let mut pose = Planar::IDENTITY;
            for (_, edge, stale) in up.iter().rev() {
                if let Some(e) = stale {
                    return Err(e.clone());
                }
                pose = pose.then(edge);
            }
            Ok(pose)
        };
        let from_in = in_ancestor(&up_from[..i])?;
        let to_in = in_ancestor(&up_to[..j])?;
        Ok(to_in.inverse().then(&from_in))
    }

    /// Whether `frame` hangs below `ancestor` (the robot's own frames hang below `odom`): a point
    /// given there moves with the robot.
    pub fn is_below(&self, frame: &str, ancestor: &str, now: f64) -> bool {
        let (frame, ancestor) = (key(frame), key(ancestor));
        frame != ancestor
            && self
                .chain(frame, now)
                .is_ok_and(|up| up.iter().any(|(f, ..)| f == ancestor))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msgs::Time;

    fn message(parent: &str, child: &str, pose: Planar) -> TfMessage {
        let header = Header {
            stamp: Time::default(),
            frame_id: parent.into(),
        };
        TfMessage::one(header, child, pose)
    }

    fn close(a: (f64, f64), b: (f64, f64)) -> bool {
        (a.0 - b.0).abs() < 1e-12 && (a.1 - b.1).abs() < 1e-12
    }

    #[test]
    fn a_goal_in_map_is_carried_into_odom() {
        // odom sits at (2, 1) in map, turned a quarter left: map's (2, 2) is odom's (1, 0).
        let mut tree = FrameTree::new(1.0);
        let odom_in_map = Planar {
            x: 2.0,
            y: 1.0,
            yaw: std::f64::consts::FRAC_PI_2,
        };
        tree.insert(&message("map", "odom", odom_in_map), false, 0.0);
        tree.insert(
            &message("odom", "base_footprint", Planar::IDENTITY),
            false,
            0.0,
        );
        let map_in_odom = tree.lookup("odom", "map", 0.5).unwrap();
        assert!(close(map_in_odom.apply((2.0, 2.0)), (1.0, 0.0)));
        // And back, and through the robot's frame (a sibling path through odom).
        let back = tree.lookup("/map", "odom", 0.5).unwrap();
        assert!(close(back.apply((1.0, 0.0)), (2.0, 2.0)));
        let base_in_map = tree.lookup("map", "base_footprint", 0.5).unwrap();
        assert!(close(base_in_map.apply((0.0, 0.0)), (2.0, 1.0)));
        assert_eq!(tree.lookup("odom", "odom", 9.0).unwrap(), Planar::IDENTITY);
    }

    #[test]
    fn unknown_unconnected_and_stale_frames_are_refused() {
        let mut tree = FrameTree::new(1.0);
        tree.insert(&message("map", "odom", Planar::IDENTITY), false, 0.0);
        tree.insert(&message("world", "dock", Planar::IDENTITY), true, 0.0);
        assert_eq!(
            tree.lookup("odom", "earth", 0.1),
            Err(TfError::UnknownFrame("earth".into()))
        );
        assert!(matches!(
            tree.lookup("odom", "dock", 0.1),
            Err(TfError::NotConnected { .. })
        ));
        match tree.lookup("odom", "map", 1.5) {
            Err(TfError::Stale { age, .. }) => assert!((age - 1.5).abs() < 1e-12),
            other => panic!("{other:?}"),
        }
        // A static transform never expires; a fresh dynamic one counts again.
        assert!(tree.lookup("world", "dock", 1e6).is_ok());
        tree.insert(&message("map", "odom", Planar::IDENTITY), false, 1.4);
        assert!(tree.lookup("odom", "map", 1.5).is_ok());
    }

    #[test]
    fn bad_transforms_are_refused_and_a_cycle_ends() {
        let mut tree = FrameTree::new(1.0);
        let nan = Planar {
            x: f64::NAN,
            ..Planar::IDENTITY
        };
        assert_eq!(tree.insert(&message("map", "odom", nan), false, 0.0), 1);
        assert_eq!(
            tree.insert(&message("odom", "odom", Planar::IDENTITY), false, 0.0),
            1
        );
        tree.insert(&message("a", "b", Planar::IDENTITY), false, 0.0);
        tree.insert(&message("b", "a", Planar::IDENTITY), false, 0.0);
        tree.insert(&message("a", "x", Planar::IDENTITY), false, 0.0);
        // a and b name each other: an error, not a hang nor a made-up transform.
        assert_eq!(tree.lookup("a", "x", 0.0), Err(TfError::Cycle("x".into())));
    }

    #[test]
    fn only_the_edges_below_the_common_ancestor_count() {
        // earth -> map goes stale; a map goal in odom uses map -> odom alone.
        let mut tree = FrameTree::new(1.0);
        tree.insert(&message("earth", "map", Planar::IDENTITY), false, 0.0);
        tree.insert(&message("map", "odom", Planar::IDENTITY), false, 1.5);
        tree.insert(
            &message("odom", "base_footprint", Planar::IDENTITY),
            false,
            1.5,
        );
        assert!(tree.lookup("odom", "map", 2.0).is_ok());
        assert!(matches!(
            tree.lookup("odom", "earth", 2.0),
            Err(TfError::Stale { .. })
        ));
        // The robot's frame hangs below odom; map does not.
        assert!(tree.is_below("base_footprint", "odom", 2.0));
        assert!(!tree.is_below("map", "odom", 2.0) && !tree.is_below("odom", "odom", 2.0));
    }
}
