//! Following a path with a policy that steers to one goal: the carrot, the progress along the
//! path, success and "no progress". Pure geometry in the path's frame; the node carries the robot
//! into it through `/tf` and the carrot back out ([`crate::policy_node`]).
//!
//! - **Progress** is the path length at the robot's projection on the nearest segment, searched
//!   from the last progress onwards within a window of path length, so it never goes back and
//!   never jumps to a later pass of a path that comes back near itself.
//! - **The carrot** is the first pose after the progress that is at least the look-ahead away
//!   from the robot (the last pose when none is): the policy was trained on goals up to a few
//!   metres away, and a carrot keeps it on the path around corners it cannot see past.
//! - **Success**: the robot within the goal tolerance of the last pose, with the progress within
//!   the look-ahead of the end (so a path that ends where it starts is driven first).
//! - **No progress**: the remaining path length did not shrink by the required progress within
//!   the patience time (near the end, where less is left, the robot must reach it within that
//!   time). The remaining length is measured from the progress.

use crate::msgs::Path;

/// How the node follows a path, each default with its source.
#[derive(Clone, Debug, PartialEq)]
pub struct FollowSettings {
    /// Look-ahead distance (m). Default 0.6: Nav2's Regulated Pure Pursuit `lookahead_dist`, the
    /// controller Nav2's docs pair with learned or goal-driven local planners.
    pub lookahead: f64,
    /// Success within this distance of the last pose (m). Default 0.25: `xy_goal_tolerance` of
    /// the goal checker in ROBOTIS `turtlebot3_navigation2/param/burger.yaml`. The final heading
    /// is not checked: the policy steers to positions.
    pub goal_tolerance: f64,
    /// The remaining path must shrink by this much (m)... Default 0.5: burger.yaml's progress
    /// checker `required_movement_radius`.
    pub required_progress: f64,
    /// ...within this time (s), or the goal is aborted. Default 10.0: burger.yaml's
    /// `movement_time_allowance`.
    pub patience: f64,
    /// Seconds without a valid command (stale or bad scan, stale odometry) before the goal is
    /// aborted. Default 0.3: burger.yaml's controller server `failure_tolerance`.
    pub failure_tolerance: f64,
}

impl Default for FollowSettings {
    fn default() -> Self {
        Self {
            lookahead: 0.6,
            goal_tolerance: 0.25,
            required_progress: 0.5,
            patience: 10.0,
            failure_tolerance: 0.3,
        }
    }
}

/// Why a path cannot be followed at all.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum InvalidPath {
    /// No poses.
    #[error("the path has no poses")]
    Empty,
    /// A NaN or infinite position.
    #[error("pose {0} of the path is not finite")]
    NotFinite(usize),
}

/// What to do this period.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Step {
    /// Steer to `(x, y)` (the path's frame).
    Carrot {
        /// The carrot.
        x: f64,
        /// See `x`.
        y: f64,
    },
    /// The last pose is reached.
    Reached,
    /// No progress within the patience time.
    NoProgress,
}

/// A path being followed.
#[derive(Clone, Debug)]
pub struct PathFollower {
    frame: String,
    points: Vec<(f64, f64)>,
    /// Path length from the first point to each point (m).
    along: Vec<f64>,
    /// The progress: the path length at the robot's projection, never decreasing (m)...
    at: f64,
    /// ...and the segment it is on (from pose `segment` to the next).
    segment: usize,
    /// The smallest remaining length so far, and when it last shrank by the required progress.
    best_remaining: f64,
    best_since: f64,
    remaining: f64,
    settings: FollowSettings,
}

impl PathFollower {
    /// A follower of `path` (its frame and positions) from `now` (s).
    pub fn new(path: &Path, settings: FollowSettings, now: f64) -> Result<Self, InvalidPath> {
        if path.poses.is_empty() {
            return Err(InvalidPath::Empty);
        }
        let mut points = Vec::with_capacity(path.poses.len());
        for (i, pose) in path.poses.iter().enumerate() {
            let p = pose.pose.position;
            if !(p.x.is_finite() && p.y.is_finite()) {
                return Err(InvalidPath::NotFinite(i));
            }
            points.push((p.x, p.y));
        }
        let mut along = Vec::with_capacity(points.len());
        let mut total = 0.0;
        for (i, &p) in points.iter().enumerate() {
            if i > 0 {
                total += distance(points[i - 1], p);
            }
            along.push(total);
        }
        Ok(Self {
            frame: path.header.frame_id.clone(),
            points,
            along,
            at: 0.0,
            segment: 0,
            best_remaining: f64::INFINITY,
            best_since: now,
            remaining: total,
            settings,
        })
    }

    /// The path's frame (empty: the odometry frame).
    pub fn frame(&self) -> &str {
        &self.frame
    }

    /// The settings.
    pub fn settings(&self) -> &FollowSettings {
        &self.settings
    }

    /// Path length left from the robot (via its progress) to the last pose (m), as of the last
    /// [`Self::step`].
    pub fn remaining(&self) -> f64 {
        self.remaining
    }

    /// The last pose.
    pub fn end(&self) -> (f64, f64) {
        *self.points.last().expect("a path has poses")
    }

    /// The step for the robot at `robot` (the path's frame) at `now` (s).
    pub fn step(&mut self, robot: (f64, f64), now: f64) -> Step {
        self.advance(robot);
        let s = &self.settings;
        let last = self.points.len() - 1;
        self.remaining = self.along[last] - self.at;
        if distance(robot, self.points[last]) <= s.goal_tolerance && self.remaining <= s.lookahead {
            return Step::Reached;
        }
        if self.best_remaining.is_infinite()
            || self.remaining <= self.best_remaining - s.required_progress
        {
            self.best_remaining = self.remaining;
            self.best_since = now;
        } else if now - self.best_since > s.patience {
            return Step::NoProgress;
        }
        let carrot = (self.segment + 1..=last)
            .find(|&i| distance(robot, self.points[i]) >= s.lookahead)
            .unwrap_or(last);
        let (x, y) = self.points[carrot];
        Step::Carrot { x, y }
    }

    /// Moves the progress to the robot's projection on the nearest segment that starts within a
    /// window of path length ahead of it, if that is further along.
    fn advance(&mut self, robot: (f64, f64)) {
        let window_end = self.at + (2.0 * self.settings.lookahead).max(1.0);
        let nearest = (self.segment..self.points.len().saturating_sub(1))
            .take_while(|&a| self.along[a] <= window_end)
            .map(|a| {
                let (p, q) = (self.points[a], self.points[a + 1]);
                let (dx, dy) = (q.0 - p.0, q.1 - p.1);
                let length_sq = dx * dx + dy * dy;
                let t = if length_sq > 0.0 {
                    (((robot.0 - p.0) * dx + (robot.1 - p.1) * dy) / length_sq).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                let foot = (p.0 + t * dx, p.1 + t * dy);
                (
                    distance(robot, foot),
                    a,
                    self.along[a] + t * length_sq.sqrt(),
                )
            })
            .min_by(|x, y| x.0.total_cmp(&y.0));
        if let Some((_, segment, along)) = nearest
            && along > self.at
        {
            (self.at, self.segment) = (along, segment);
        }
    }
}

fn distance(a: (f64, f64), b: (f64, f64)) -> f64 {
    (a.0 - b.0).hypot(a.1 - b.1)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msgs::{Header, Point, Pose, PoseStamped};

    fn path(points: &[(f64, f64)]) -> Path {
        Path {
            header: Header {
                frame_id: "map".into(),
                ..Header::default()
            },
            poses: points
                .iter()
                .map(|&(x, y)| PoseStamped {
                    pose: Pose {
                        position: Point { x, y, z: 0.0 },
                        ..Pose::default()
                    },
                    ..PoseStamped::default()
                })
                .collect(),
        }
    }

    /// An L: 2 m along x, then 2 m along y, a pose every 0.1 m.
    fn corner() -> Path {
        let mut p: Vec<(f64, f64)> = (0..=20).map(|i| (0.1 * i as f64, 0.0)).collect();
        p.extend((1..=20).map(|i| (2.0, 0.1 * i as f64)));
        path(&p)
    }

    fn carrot(step: Step) -> (f64, f64) {
        match step {
            Step::Carrot { x, y } => (x, y),
            other => panic!("{other:?}"),
        }
    }

    /// Steps the robot in 5 cm moves from `from` to `to` (a robot moves 3 cm a period), a
    /// period of 0.2 s apart from `t`; the last step.
    fn walk(f: &mut PathFollower, from: (f64, f64), to: (f64, f64), t: &mut f64) -> Step {
        let n = ((to.0 - from.0).hypot(to.1 - from.1) / 0.05)
            .ceil()
            .max(1.0) as usize;
        let mut step = Step::NoProgress;
        for k in 1..=n {
            let a = k as f64 / n as f64;
            *t += 0.2;
            step = f.step(
                (from.0 + a * (to.0 - from.0), from.1 + a * (to.1 - from.1)),
                *t,
            );
        }
        step
    }

    #[test]
    fn the_carrot_is_the_first_pose_a_lookahead_away_and_rounds_the_corner() {
        let mut f = PathFollower::new(&corner(), FollowSettings::default(), 0.0).unwrap();
        let (x, y) = carrot(f.step((0.0, 0.0), 0.0));
        assert!((x - 0.6).abs() < 1e-9 && y == 0.0, "({x}, {y})");
        assert!((f.remaining() - 4.0).abs() < 1e-9);
        // Near the corner the carrot is on the second leg.
        let mut t = 0.0;
        let (x, y) = carrot(walk(&mut f, (0.0, 0.0), (1.8, 0.0), &mut t));
        assert!(x == 2.0 && y > 0.5, "({x}, {y})");
        // Near the end it is the last pose; within the tolerance the path is done.
        let step = walk(&mut f, (1.8, 0.0), (2.0, 0.2), &mut t);
        assert!(matches!(step, Step::Carrot { .. }));
        assert_eq!(
            carrot(walk(&mut f, (2.0, 0.2), (2.0, 1.6), &mut t)),
            (2.0, 2.0)
        );
        assert_eq!(walk(&mut f, (2.0, 1.6), (2.0, 1.8), &mut t), Step::Reached);
    }

    #[test]
    fn progress_never_goes_back() {
        let mut f = PathFollower::new(&corner(), FollowSettings::default(), 0.0).unwrap();
        let mut t = 0.0;
        carrot(walk(&mut f, (0.0, 0.0), (1.5, 0.0), &mut t));
        let ahead = f.remaining();
        assert!((ahead - 2.5).abs() < 1e-9, "{ahead}");
        // The robot backs off 1 m: the carrot and the remaining length stay at the progress.
        let (x, _) = carrot(walk(&mut f, (1.5, 0.0), (0.5, 0.0), &mut t));
        assert!(x >= 1.5, "{x}");
        assert_eq!(f.remaining(), ahead);
    }

    #[test]
    fn a_path_that_ends_where_it_starts_is_driven_first() {
        let mut p: Vec<(f64, f64)> = (0..=10).map(|i| (0.1 * i as f64, 0.0)).collect();
        p.extend((1..=10).map(|i| (1.0 - 0.1 * i as f64, 0.05)));
        let mut f = PathFollower::new(&path(&p), FollowSettings::default(), 0.0).unwrap();
        assert!(matches!(f.step((0.0, 0.0), 0.0), Step::Carrot { .. }));
        carrot(f.step((0.9, 0.0), 1.0));
        carrot(f.step((0.6, 0.05), 2.0));
        assert_eq!(f.step((0.1, 0.05), 3.0), Step::Reached);
    }

    #[test]
    fn no_progress_for_the_patience_time_gives_up_and_progress_resets_it() {
        let settings = FollowSettings {
            patience: 2.0,
            ..FollowSettings::default()
        };
        let mut f = PathFollower::new(&corner(), settings, 0.0).unwrap();
        for k in 0..=20 {
            let t = 0.1 * f64::from(k);
            assert!(matches!(f.step((0.0, 0.0), t), Step::Carrot { .. }), "{t}");
        }
        assert_eq!(f.step((0.0, 0.0), 2.1), Step::NoProgress);
        // Moving 0.5 m along the path starts the patience again.
        let mut f = PathFollower::new(&corner(), f.settings().clone(), 0.0).unwrap();
        f.step((0.0, 0.0), 0.0);
        assert!(matches!(f.step((0.5, 0.0), 1.9), Step::Carrot { .. }));
        assert!(matches!(f.step((0.5, 0.0), 3.8), Step::Carrot { .. }));
        assert_eq!(f.step((0.5, 0.0), 4.0), Step::NoProgress);
    }

    #[test]
    fn the_remaining_length_is_measured_from_the_robots_projection_on_a_sparse_path() {
        let mut f = PathFollower::new(
            &path(&[(0.0, 0.0), (3.0, 0.0)]),
            FollowSettings::default(),
            0.0,
        )
        .unwrap();
        carrot(f.step((1.0, 0.2), 0.0));
        assert!((f.remaining() - 2.0).abs() < 1e-9, "{}", f.remaining());
        carrot(f.step((2.0, -0.1), 1.0));
        assert!((f.remaining() - 1.0).abs() < 1e-9, "{}", f.remaining());
    }

    #[test]
    fn empty_and_non_finite_paths_are_invalid() {
        let s = FollowSettings::default;
        assert_eq!(
            PathFollower::new(&path(&[]), s(), 0.0).unwrap_err(),
            InvalidPath::Empty
        );
        assert_eq!(
            PathFollower::new(&path(&[(0.0, 0.0), (f64::NAN, 1.0)]), s(), 0.0).unwrap_err(),
            InvalidPath::NotFinite(1)
        );
    }
}
