//! The world: a `rapier2d` [`ColliderSet`] built from a [`Scenario`] (walls as cuboids, cylinders and
//! the robot as balls), the obstacles' motion on the simulated clock, and the 24-ray LIDAR.
//!
//! # One source of truth, a fast hot path
//! The colliders are built once from the scenario. The LIDAR does not go through rapier's query
//! pipeline (~230 ns a ray, measured): [`World`] keeps a flat list of the colliders' parry shapes and
//! poses ([`RayTarget`], read back from the colliders) and brute-forces parry's
//! `RayCast::cast_local_ray` over it (~7 ns a shape and ray). When an obstacle moves, both its
//! target and its collider are updated, so [`World::colliders`] always shows the current world.
//!
//! The world is kinematic: nothing is pushed by contact forces, so no `PhysicsPipeline` is stepped.
//! Random-walk obstacles are reflected off other shapes with parry's `contact` query.

use core::f32::consts::TAU;

use policy_core::state::{N_RAYS, Pose};
use rand::RngExt;
use rapier2d::parry::query::{self, Ray, RayCast};
use rapier2d::parry::shape::{Ball, Cuboid, Shape};
use rapier2d::prelude::{ColliderBuilder, ColliderHandle, ColliderSet};

use crate::scenario::{Motion, Scenario};

/// parry's 2D vector and pose types (glam based in rapier 0.36).
pub use rapier2d::math::{Pose as Pose2, Vector as Vec2};

/// Smallest range reported for a hit. A ray that starts inside a shape has time of impact 0,
/// which the range cleaning rule would read as "no return"; it is reported as this instead, and
/// cleaned up to `range_min` (closer than the sensor can see).
pub const MIN_HIT: f32 = 1e-4;

/// The shape of a ray target, kept concrete so the hot loop inlines parry's ray casts.
#[derive(Clone, Debug)]
pub enum TargetShape {
    /// A cylinder (or the robot).
    Ball(Ball),
    /// A wall.
    Cuboid(Cuboid),
}

impl TargetShape {
    fn as_dyn(&self) -> &dyn Shape {
        match self {
            Self::Ball(b) => b,
            Self::Cuboid(c) => c,
        }
    }
}

/// One collider as the LIDAR sees it: its shape and its current pose.
#[derive(Clone, Debug)]
pub struct RayTarget {
    /// The collider's shape.
    pub shape: TargetShape,
    /// The collider's pose in the world.
    pub pose: Pose2,
    /// The collider it mirrors.
    pub handle: ColliderHandle,
    /// Radius of a circle about the pose's origin that holds the whole shape (m), slightly
    /// enlarged, to skip rays that cannot hit it.
    pub bound: f32,
}

impl RayTarget {
    /// Time of impact of a world-frame ray with unit direction, if below `max`.
    #[inline]
    fn cast(&self, ray: &Ray, max: f32) -> Option<f32> {
        let local = ray.inverse_transform_by(&self.pose);
        match &self.shape {
            TargetShape::Ball(b) => b.cast_local_ray(&local, max, true),
            TargetShape::Cuboid(c) => c.cast_local_ray(&local, max, true),
        }
    }
}

/// Dynamic state of one obstacle.
#[derive(Clone, Debug)]
struct Mover {
    /// Index of the obstacle's target in `World::targets`.
    target: usize,
    start: [f32; 2],
    radius: f32,
    motion: Motion,
    pos: [f32; 2],
    /// Random walk: heading (rad) and time left before the next heading draw (s).
    heading: f32,
    time_to_turn: f32,
}

/// The simulated world of one environment.
#[derive(Clone, Debug)]
pub struct World {
    colliders: ColliderSet,
    wall_handles: Vec<ColliderHandle>,
    obstacle_handles: Vec<ColliderHandle>,
    robot_handle: ColliderHandle,
    robot_radius: f32,
    /// Walls then obstacles, in scenario order (the robot is not a ray target).
    targets: Vec<RayTarget>,
    movers: Vec<Mover>,
    /// Unit direction of each ray in the robot frame: ray i at i * 2 pi / 24, counter-clockwise.
    ray_dirs: [[f32; 2]; N_RAYS],
}

fn shape_of(colliders: &ColliderSet, h: ColliderHandle) -> (TargetShape, Pose2) {
    let c = &colliders[h];
    let shape = if let Some(b) = c.shape().as_ball() {
        TargetShape::Ball(*b)
    } else if let Some(q) = c.shape().as_cuboid() {
        TargetShape::Cuboid(*q)
    } else {
        unreachable!("World::new builds only balls and cuboids")
    };
    (shape, *c.position())
}

impl World {
    /// Builds the colliders of `scenario` and the robot (a ball of `robot_radius`, m) at the start pose.
    pub fn new(scenario: &Scenario, robot_radius: f32) -> Self {
        let mut colliders = ColliderSet::new();
        let wall_handles: Vec<_> = scenario
            .walls
            .iter()
            .map(|w| {
                let pose = Pose2::new(Vec2::new(w.center[0], w.center[1]), w.yaw);
                colliders.insert(
                    ColliderBuilder::cuboid(0.5 * w.size[0], 0.5 * w.size[1]).position(pose),
                )
            })
            .collect();
        let obstacle_handles: Vec<_> = scenario
            .obstacles
            .iter()
            .map(|o| {
                colliders.insert(
                    ColliderBuilder::ball(o.radius)
                        .translation(Vec2::new(o.center[0], o.center[1])),
                )
            })
            .collect();
        let s = scenario.robot.start;
        let robot_handle = colliders.insert(
            ColliderBuilder::ball(robot_radius)
                .position(Pose2::new(Vec2::new(s.x, s.y), s.yaw))
                .sensor(true),
        );

        let targets: Vec<RayTarget> = wall_handles
            .iter()
            .chain(&obstacle_handles)
            .map(|&handle| {
                let (shape, pose) = shape_of(&colliders, handle);
                let bound = match &shape {
                    TargetShape::Ball(b) => b.radius,
                    TargetShape::Cuboid(c) => c.half_extents.length(),
                } * 1.0001
                    + 1e-5;
                RayTarget {
                    shape,
                    pose,
                    handle,
                    bound,
                }
            })
            .collect();
        let movers = scenario
            .obstacles
            .iter()
            .enumerate()
            .map(|(i, o)| Mover {
                target: wall_handles.len() + i,
                start: o.center,
                radius: o.radius,
                motion: o.motion.clone(),
                pos: o.center,
                heading: 0.0,
                time_to_turn: f32::INFINITY,
            })
            .collect();
        let ray_dirs = core::array::from_fn(|i| {
            let a = i as f32 * TAU / N_RAYS as f32;
            [a.cos(), a.sin()]
        });
        Self {
            colliders,
            wall_handles,
            obstacle_handles,
            robot_handle,
            robot_radius,
            targets,
            movers,
            ray_dirs,
        }
    }

    /// The rapier colliders (walls, obstacles at their current positions, the robot).
    pub fn colliders(&self) -> &ColliderSet {
        &self.colliders
    }

    /// Collider handles of the walls, in scenario order.
    pub fn wall_handles(&self) -> &[ColliderHandle] {
        &self.wall_handles
    }

    /// Collider handles of the obstacles, in scenario order.
    pub fn obstacle_handles(&self) -> &[ColliderHandle] {
        &self.obstacle_handles
    }

    /// Collider handle of the robot's disc.
    pub fn robot_handle(&self) -> ColliderHandle {
        self.robot_handle
    }

    /// What the LIDAR sees: walls then obstacles.
    pub fn targets(&self) -> &[RayTarget] {
        &self.targets
    }

    /// Current centre of obstacle `i` (m), scenario order.
    pub fn obstacle_position(&self, i: usize) -> [f32; 2] {
        self.movers[i].pos
    }

    /// Number of obstacles.
    pub fn n_obstacles(&self) -> usize {
        self.movers.len()
    }

    /// Puts the obstacles back at their start positions; random walkers draw a heading and a turn time.
    pub fn reset(&mut self, rng: &mut impl rand::Rng) {
        for i in 0..self.movers.len() {
            let m = &mut self.movers[i];
            m.pos = m.start;
            if let Motion::RandomWalk { turn_interval, .. } = m.motion {
                m.heading = rng.random_range(0.0..TAU);
                m.time_to_turn = draw_interval(rng, turn_interval);
            }
            self.sync_mover(i);
        }
    }

    /// Moves the obstacles to simulated time `time` (s since reset), `dt` (s) after the last call.
    ///
    /// Orbits are evaluated in closed form at `time` (no drift); random walks advance by `dt`.
    pub fn advance(&mut self, time: f64, dt: f32, rng: &mut impl rand::Rng) {
        for i in 0..self.movers.len() {
            let m = &self.movers[i];
            match m.motion {
                Motion::Static => continue,
                Motion::Orbit {
                    center,
                    angular_speed,
                } => {
                    let a = angular_speed as f64 * time;
                    let (s, c) = a.sin_cos();
                    let (dx, dy) = (
                        (m.start[0] - center[0]) as f64,
                        (m.start[1] - center[1]) as f64,
                    );
                    let pos = [
                        (center[0] as f64 + c * dx - s * dy) as f32,
                        (center[1] as f64 + s * dx + c * dy) as f32,
                    ];
                    self.movers[i].pos = pos;
                }
                Motion::RandomWalk {
                    speed,
                    turn_interval,
                } => self.random_walk(i, speed, turn_interval, dt, rng),
            }
            self.sync_mover(i);
        }
    }

    fn random_walk(
        &mut self,
        i: usize,
        speed: f32,
        turn_interval: [f32; 2],
        dt: f32,
        rng: &mut impl rand::Rng,
    ) {
        let m = &mut self.movers[i];
        m.time_to_turn -= dt;
        while m.time_to_turn <= 0.0 {
            m.heading = rng.random_range(0.0..TAU);
            m.time_to_turn += draw_interval(rng, turn_interval);
        }
        let (s, c) = m.heading.sin_cos();
        let mut vel = Vec2::new(c * speed, s * speed);
        let mut pos = Vec2::new(m.pos[0], m.pos[1]) + vel * dt;
        let ball = Ball::new(m.radius);
        let own = m.target;
        for (k, t) in self.targets.iter().enumerate() {
            if k == own {
                continue;
            }
            if (t.pose.translation - pos).length() > t.bound + m.radius {
                continue; // bounding circles apart: no contact
            }
            let here = Pose2::from_translation(pos);
            // Unsupported cannot happen for ball/ball and ball/cuboid.
            if let Ok(Some(contact)) = query::contact(&here, &ball, &t.pose, t.shape.as_dyn(), 0.0)
                && contact.dist <= 0.0
            {
                let n = contact.normal1; // from this obstacle towards the other shape
                pos += n * contact.dist; // push out of the penetration
                let vn = vel.dot(n);
                if vn > 0.0 {
                    vel -= n * (2.0 * vn); // mirror reflection
                }
            }
        }
        let m = &mut self.movers[i];
        m.pos = [pos.x, pos.y];
        m.heading = vel.y.atan2(vel.x);
    }

    fn sync_mover(&mut self, i: usize) {
        let m = &self.movers[i];
        let p = Vec2::new(m.pos[0], m.pos[1]);
        let t = &mut self.targets[m.target];
        t.pose = Pose2::from_translation(p);
        if let Some(c) = self.colliders.get_mut(t.handle) {
            c.set_translation(p);
        }
    }

    /// Moves the robot's collider (kept for queries and pictures; the LIDAR ignores it).
    pub fn set_robot_pose(&mut self, pose: Pose) {
        if let Some(c) = self.colliders.get_mut(self.robot_handle) {
            c.set_position(Pose2::new(Vec2::new(pose.x, pose.y), pose.yaw));
        }
    }

    /// True range (m) of each ray from `pose` to the nearest shape, or `range_max` where nothing is
    /// hit within `range_max` (no return). No noise; hits are at least [`MIN_HIT`].
    pub fn cast_rays(&self, pose: Pose, range_max: f32, out: &mut [f32; N_RAYS]) -> [bool; N_RAYS] {
        let (s, c) = pose.yaw.sin_cos();
        let origin = Vec2::new(pose.x, pose.y);
        let mut hit = [false; N_RAYS];
        for (i, d) in self.ray_dirs.iter().enumerate() {
            let dir = Vec2::new(c * d[0] - s * d[1], s * d[0] + c * d[1]);
            let ray = Ray::new(origin, dir);
            let mut best = range_max;
            for t in &self.targets {
                // Bounding-circle cull: skip a shape whose circle lies behind the ray, beside it,
                // or beyond the best hit so far. Conservative, so the result is the same.
                let v = t.pose.translation - origin;
                let along = v.dot(dir);
                let beside2 = v.length_squared() - along * along;
                if along + t.bound < 0.0 || beside2 > t.bound * t.bound || along - t.bound > best {
                    continue;
                }
                if let Some(toi) = t.cast(&ray, best) {
                    best = toi;
                    hit[i] = true;
                }
            }
            out[i] = if hit[i] { best.max(MIN_HIT) } else { range_max };
        }
        hit
    }

    /// Distance (m) from the robot's disc at `pose` to the nearest shape; negative or zero when
    /// they overlap. For checks and tests, not the hot path.
    pub fn robot_clearance(&self, pose: Pose) -> f32 {
        self.disc_clearance([pose.x, pose.y], self.robot_radius, usize::MAX)
    }

    /// Distance (m) from obstacle `i` to the nearest other shape (walls and obstacles); negative
    /// when they overlap. For checks and tests.
    pub fn obstacle_clearance(&self, i: usize) -> f32 {
        let m = &self.movers[i];
        self.disc_clearance(m.pos, m.radius, m.target)
    }

    fn disc_clearance(&self, center: [f32; 2], radius: f32, skip: usize) -> f32 {
        let ball = Ball::new(radius);
        let here = Pose2::from_translation(Vec2::new(center[0], center[1]));
        self.targets
            .iter()
            .enumerate()
            .filter(|(k, _)| *k != skip)
            .map(
                |(_, t)| match query::contact(&here, &ball, &t.pose, t.shape.as_dyn(), f32::MAX) {
                    Ok(Some(c)) => c.dist,
                    _ => f32::INFINITY,
                },
            )
            .fold(f32::INFINITY, f32::min)
    }
}

fn draw_interval(rng: &mut impl rand::Rng, [a, b]: [f32; 2]) -> f32 {
    if b > a { rng.random_range(a..b) } else { a }
}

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
