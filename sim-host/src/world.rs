//! The world: a `rapier2d` scene built from a [`Scenario`], the obstacles' motion on the simulated
//! clock, and the 24-ray LIDAR.
//!
//! # The scene
//! - The walls, and the cylinders whose motion is `static`, are colliders (cuboids, balls) on one
//!   fixed rigid body, the room.
//! - Every moving cylinder is a ball collider on its own position-based kinematic body. Orbits are
//!   evaluated in closed form at the simulated time (no drift); random walks advance one period
//!   along their heading and bounce.
//! - The robot is a sensor ball on a position-based kinematic body. Its collider is disabled: it
//!   follows the robot (for queries and pictures) but takes no part in collision detection, so
//!   neither the walkers nor the LIDAR see it.
//!
//! Nothing is pushed by forces, so there is no solver to run: the bodies are moved by pose, rapier
//! carries every move to the bodies' colliders at once, and a rapier [`CollisionPipeline`] (broad
//! phase and narrow phase, no dynamics) updates the broad phase's BVH and the contact manifolds
//! whenever something reads them: after every move in a world with random walkers, or when the
//! LIDAR casts through the query pipeline. (A world of orbits and static cylinders scanned by the
//! brute force needs neither, and skips the pipeline: its cost would be most of such a step.)
//! [`World::bodies`] and [`World::colliders`] always show the current world. The broad phase's
//! BVH is built from the whole scene at the first step and then refitted as shapes move, without
//! rapier's incremental re-optimisation, which ran on every step of these small worlds and cost
//! about 6,000 instructions a step in scenario (c) (13% of the step), whose LIDAR does not even
//! read the BVH.
//!
//! # Random walkers
//! A walker's collider enables kinematic-fixed and kinematic-kinematic contacts (rapier computes
//! neither by default). After the collision step that moved it, every contact of its narrow-phase
//! manifolds at a distance <= 0 pushes it out along the contact normal (half the depth against
//! another walker, which is pushed the other half) and mirrors its velocity if it moves into the
//! other shape. Contacts are applied in the order of the other collider's index, so the bounce does
//! not depend on the contact graph's history. Walkers that bounced are moved and the pipeline steps
//! again before anything looks at the world.
//!
//! # LIDAR
//! [`World::cast_rays`] has two casters that give identical ranges (tested on every scenario and on
//! random worlds): [`RayCaster::QueryPipeline`], rapier's `QueryPipeline` over the broad phase's
//! BVH, and [`RayCaster::BruteForce`], parry's ray casts over a flat copy of the colliders' shapes
//! and poses ([`RayTarget`], refreshed from the [`ColliderSet`] after every move) with a
//! bounding-circle cull. The brute force is faster in small worlds; [`RayCaster::Auto`] (the
//! default) picks it up to [`AUTO_BRUTE_FORCE_MAX_SHAPES`] shapes (measured, docs/PERFORMANCE.md).

use core::f32::consts::TAU;
use core::fmt;

use policy_core::state::{N_RAYS, Pose};
use rand::RngExt;
use rapier2d::parry::query::{self, PointQuery, Ray, RayCast};
use rapier2d::parry::shape::{Ball, Cuboid, Shape};
use rapier2d::prelude::{
    ActiveCollisionTypes, BroadPhaseBvh, BvhOptimizationStrategy, ColliderBuilder, ColliderHandle,
    ColliderSet, CollisionPipeline, IslandManager, NarrowPhase, QueryFilter, RigidBodyBuilder,
    RigidBodyHandle, RigidBodySet,
};

use crate::scenario::{Motion, Scenario};
use crate::sensor::MIN_HIT;

/// parry's 2D vector and pose types (glam based in rapier 0.36).
pub use rapier2d::math::{Pose as Pose2, Vector as Vec2};

/// Largest number of shapes the LIDAR sees (walls and cylinders) for which [`RayCaster::Auto`]
/// uses the brute force; above it, the query pipeline. Measured by `cargo bench -p sim-host
/// --bench scaling` on the 2-core Xeon sandbox (docs/PERFORMANCE.md, "Simulator scaling
/// (Rapier)"): a whole world step (obstacles move, then the scan) costs the same both ways at
/// about 148 shapes; a lone scan of a world at rest breaks even sooner, at about 84.
pub const AUTO_BRUTE_FORCE_MAX_SHAPES: usize = 150;

/// How [`World::cast_rays`] finds the nearest shape along each ray. Every caster gives the same
/// ranges.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum RayCaster {
    /// [`RayCaster::BruteForce`] for worlds of at most [`AUTO_BRUTE_FORCE_MAX_SHAPES`] shapes,
    /// [`RayCaster::QueryPipeline`] above. Default.
    #[default]
    Auto,
    /// parry's ray cast on every shape ([`World::targets`]) whose bounding circle the ray can reach.
    BruteForce,
    /// rapier's `QueryPipeline::cast_ray` over the broad phase's BVH.
    QueryPipeline,
}

/// The shape of a ray target, kept concrete so the hot loop inlines parry's ray casts.
#[derive(Clone, Debug)]
pub enum TargetShape {
    /// A cylinder.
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

/// One collider as the brute-force LIDAR sees it: its shape and its current pose.
#[derive(Clone, Debug)]
pub struct RayTarget {
    /// The collider's shape.
    pub shape: TargetShape,
    /// The collider's pose in the world (a copy of the collider's, refreshed when it moves).
    pub pose: Pose2,
    /// The collider it mirrors.
    pub handle: ColliderHandle,
    /// Radius of a circle about the pose's origin that holds the whole shape (m), slightly
    /// enlarged, to skip rays that cannot hit it.
    pub bound: f32,
}

impl RayTarget {
    /// Time of impact of a world-frame ray with unit direction, if at most `max`.
    #[inline]
    fn cast(&self, ray: &Ray, max: f32) -> Option<f32> {
        let local = ray.inverse_transform_by(&self.pose);
        match &self.shape {
            TargetShape::Ball(b) => b.cast_local_ray(&local, max, true),
            TargetShape::Cuboid(c) => c.cast_local_ray(&local, max, true),
        }
    }
}

/// A ray target prepared for one scan from one robot pose: the ray's origin in the shape's frame
/// and the rotation from the robot's frame to the shape's, so that casting a beam (a unit
/// direction in the robot's frame) is a rotation and a closed form (slab test for a box, the
/// quadratic for a disc). Solid shapes: a beam that starts inside reads 0.
#[derive(Clone, Copy, Debug)]
pub struct BeamTarget {
    /// The robot's centre in the shape's frame (for a ball: relative to its centre, world axes).
    origin: Vec2,
    /// cos and sin of the angle from the robot's frame to the shape's.
    rotation: (f32, f32),
    /// Half extents of a box, or `(radius, -1)` for a ball.
    extent: Vec2,
}

impl BeamTarget {
    /// `target` as seen from `pose`.
    pub fn new(target: &RayTarget, pose: Pose) -> Self {
        let (s, c) = pose.yaw.sin_cos();
        let world = Vec2::new(pose.x, pose.y);
        match &target.shape {
            TargetShape::Ball(b) => Self {
                origin: world - target.pose.translation,
                rotation: (c, s),
                extent: Vec2::new(b.radius, -1.0),
            },
            TargetShape::Cuboid(q) => {
                let (tc, ts) = (target.pose.rotation.re, target.pose.rotation.im);
                Self {
                    origin: target.pose.inverse_transform_point(world),
                    // The angle robot yaw - shape yaw.
                    rotation: (c * tc + s * ts, s * tc - c * ts),
                    extent: q.half_extents,
                }
            }
        }
    }

    /// Distance along the beam of direction `dir` (robot frame) to the shape, if at most `max`.
    #[inline]
    pub fn cast(&self, dir: [f32; 2], max: f32) -> Option<f32> {
        let (c, s) = self.rotation;
        let d = Vec2::new(c * dir[0] - s * dir[1], s * dir[0] + c * dir[1]);
        let o = self.origin;
        if self.extent.y < 0.0 {
            let r = self.extent.x;
            let b = o.dot(d);
            let cc = o.length_squared() - r * r;
            if cc <= 0.0 {
                return Some(0.0);
            }
            if b > 0.0 {
                return None;
            }
            let disc = b * b - cc;
            if disc < 0.0 {
                return None;
            }
            let t = -b - disc.sqrt();
            return (t <= max).then_some(t.max(0.0));
        }
        let h = self.extent;
        let (mut near, mut far) = (0.0f32, max);
        for (o, d, h) in [(o.x, d.x, h.x), (o.y, d.y, h.y)] {
            if d == 0.0 {
                if o.abs() > h {
                    return None;
                }
                continue;
            }
            let inv = 1.0 / d;
            let (a, b) = ((-h - o) * inv, (h - o) * inv);
            let (a, b) = if a < b { (a, b) } else { (b, a) };
            near = near.max(a);
            far = far.min(b);
            if near > far {
                return None;
            }
        }
        Some(near)
    }
}

/// One cylinder of the scenario.
#[derive(Clone, Debug)]
struct Obstacle {
    /// Its collider (user data: the obstacle's index + 1).
    collider: ColliderHandle,
    /// Its kinematic body; `None` for a static cylinder (a collider on the room).
    body: Option<RigidBodyHandle>,
    /// Index of its ray target in `World::targets`.
    target: usize,
    start: [f32; 2],
    radius: f32,
    motion: Motion,
    /// Random walk: heading (rad) and time left before the next heading draw (s).
    heading: f32,
    time_to_turn: f32,
    /// Pedestrian: the goal walked to (m) and the velocity (m/s) of the last period.
    goal: [f32; 2],
    velocity: Vec2,
}

/// rapier's [`CollisionPipeline`] holds only scratch buffers and is not `Clone`: a clone starts
/// with fresh ones.
struct Pipeline(CollisionPipeline);

impl Clone for Pipeline {
    fn clone(&self) -> Self {
        Self(CollisionPipeline::new())
    }
}

/// A contact of a walker found in the narrow phase: the other collider's index, the normal from
/// the walker towards it, the signed distance, and whether the other is a walker too.
type WalkerContact = (u32, Vec2, f32, bool);

/// The simulated world of one environment.
#[derive(Clone)]
pub struct World {
    bodies: RigidBodySet,
    colliders: ColliderSet,
    broad_phase: BroadPhaseBvh,
    narrow_phase: NarrowPhase,
    /// Stays empty: the collision pipeline neither integrates nor puts bodies to sleep.
    islands: IslandManager,
    pipeline: Pipeline,
    wall_handles: Vec<ColliderHandle>,
    obstacle_handles: Vec<ColliderHandle>,
    robot_body: RigidBodyHandle,
    robot_handle: ColliderHandle,
    robot_radius: f32,
    /// Walls then obstacles, in scenario order (the robot is not a ray target).
    targets: Vec<RayTarget>,
    obstacles: Vec<Obstacle>,
    /// Whether some obstacle moves (else nothing but the robot ever changes).
    any_mover: bool,
    /// Whether some obstacle walks at random (its bounce reads the narrow phase).
    any_walker: bool,
    /// The caster of [`World::cast_rays`] (never `Auto`).
    caster: RayCaster,
    /// Scratch space for one walker's contacts.
    contacts: Vec<WalkerContact>,
    /// What the pedestrians know of the room (goal area, walls for ORCA).
    pedestrians: crate::pedestrians::Crowd,
    /// The robot's position at the last `advance`, for its velocity as pedestrians see it.
    robot_before: Option<Vec2>,
    /// Unit direction of each ray in the robot frame: ray i at i * 2 pi / 24, counter-clockwise.
    ray_dirs: [[f32; 2]; N_RAYS],
}

impl fmt::Debug for World {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("World")
            .field("walls", &self.wall_handles.len())
            .field("obstacles", &self.obstacles)
            .field("robot", self.bodies[self.robot_body].position())
            .field("caster", &self.caster)
            .finish_non_exhaustive()
    }
}

fn target_of(colliders: &ColliderSet, handle: ColliderHandle) -> RayTarget {
    let c = &colliders[handle];
    let (shape, bound) = if let Some(b) = c.shape().as_ball() {
        (TargetShape::Ball(*b), b.radius)
    } else if let Some(q) = c.shape().as_cuboid() {
        (TargetShape::Cuboid(*q), q.half_extents.length())
    } else {
        unreachable!("World::new builds only balls and cuboids")
    };
    RayTarget {
        shape,
        pose: *c.position(),
        handle,
        bound: bound * 1.0001 + 1e-5,
    }
}

/// The walls of `scenario`, as cuboid colliders on the fixed body `room`, in scenario order.
fn insert_walls(
    bodies: &mut RigidBodySet,
    colliders: &mut ColliderSet,
    room: RigidBodyHandle,
    scenario: &Scenario,
) -> Vec<ColliderHandle> {
    scenario
        .walls
        .iter()
        .map(|w| {
            let pose = Pose2::new(Vec2::new(w.center[0], w.center[1]), w.yaw);
            colliders.insert_with_parent(
                ColliderBuilder::cuboid(0.5 * w.size[0], 0.5 * w.size[1]).position(pose),
                room,
                bodies,
            )
        })
        .collect()
}

/// The cylinders of `scenario`, in scenario order: a static one a ball on the fixed body `room`,
/// a moving one a ball on its own kinematic body. Their ray targets follow the `walls` walls'.
fn insert_obstacles(
    bodies: &mut RigidBodySet,
    colliders: &mut ColliderSet,
    room: RigidBodyHandle,
    scenario: &Scenario,
    walls: usize,
) -> Vec<Obstacle> {
    let mut obstacles = Vec::with_capacity(scenario.obstacles.len());
    for (i, o) in scenario.obstacles.iter().enumerate() {
        let center = Vec2::new(o.center[0], o.center[1]);
        // The collider's user data is the obstacle's index + 1 (0: not an obstacle).
        let ball = ColliderBuilder::ball(o.radius).user_data(i as u128 + 1);
        let (collider, body) = match o.motion {
            Motion::Static => (
                colliders.insert_with_parent(ball.translation(center), room, bodies),
                None,
            ),
            Motion::Orbit { .. } | Motion::RandomWalk { .. } | Motion::Pedestrian { .. } => {
                let ball = if bounces(&o.motion) {
                    ball.active_collision_types(ActiveCollisionTypes::all())
                } else {
                    ball
                };
                let body =
                    bodies.insert(RigidBodyBuilder::kinematic_position_based().translation(center));
                (colliders.insert_with_parent(ball, body, bodies), Some(body))
            }
        };
        obstacles.push(Obstacle {
            collider,
            body,
            target: walls + i,
            start: o.center,
            radius: o.radius,
            motion: o.motion.clone(),
            heading: 0.0,
            time_to_turn: f32::INFINITY,
            goal: o.center,
            velocity: Vec2::ZERO,
        });
    }
    obstacles
}

/// The robot at `start`: a disabled sensor ball of `robot_radius` (m) on a kinematic body, so
/// that it takes no part in collision detection.
fn insert_robot(
    bodies: &mut RigidBodySet,
    colliders: &mut ColliderSet,
    start: Pose,
    robot_radius: f32,
) -> (RigidBodyHandle, ColliderHandle) {
    let robot_body = bodies.insert(
        RigidBodyBuilder::kinematic_position_based()
            .pose(Pose2::new(Vec2::new(start.x, start.y), start.yaw)),
    );
    let robot_handle = colliders.insert_with_parent(
        ColliderBuilder::ball(robot_radius)
            .sensor(true)
            .enabled(false),
        robot_body,
        bodies,
    );
    (robot_body, robot_handle)
}

impl World {
    /// Builds the rapier scene of `scenario` and the robot (a ball of `robot_radius`, m) at the
    /// start pose, with [`RayCaster::Auto`].
    pub fn new(scenario: &Scenario, robot_radius: f32) -> Self {
        let mut bodies = RigidBodySet::new();
        let mut colliders = ColliderSet::new();
        let room = bodies.insert(RigidBodyBuilder::fixed());
        let wall_handles = insert_walls(&mut bodies, &mut colliders, room, scenario);
        let obstacles = insert_obstacles(
            &mut bodies,
            &mut colliders,
            room,
            scenario,
            wall_handles.len(),
        );
        let (robot_body, robot_handle) = insert_robot(
            &mut bodies,
            &mut colliders,
            scenario.robot.start,
            robot_radius,
        );
        let obstacle_handles: Vec<_> = obstacles.iter().map(|o| o.collider).collect();
        let ray_dirs = core::array::from_fn(|i| {
            let a = i as f32 * TAU / N_RAYS as f32;
            [a.cos(), a.sin()]
        });
        let mut world = Self {
            bodies,
            colliders,
            broad_phase: BroadPhaseBvh::with_optimization_strategy(BvhOptimizationStrategy::None),
            narrow_phase: NarrowPhase::new(),
            islands: IslandManager::new(),
            pipeline: Pipeline(CollisionPipeline::new()),
            wall_handles,
            obstacle_handles,
            robot_body,
            robot_handle,
            robot_radius,
            targets: Vec::new(),
            any_mover: obstacles.iter().any(|o| o.body.is_some()),
            any_walker: obstacles.iter().any(|o| bounces(&o.motion)),
            pedestrians: crate::pedestrians::Crowd::new(scenario),
            obstacles,
            caster: RayCaster::BruteForce,
            contacts: Vec::new(),
            robot_before: None,
            ray_dirs,
        };
        world.detect_collisions();
        world.targets = world
            .wall_handles
            .iter()
            .chain(&world.obstacle_handles)
            .map(|&h| target_of(&world.colliders, h))
            .collect();
        world.set_ray_caster(RayCaster::Auto);
        world
    }

    /// Chooses the caster of [`World::cast_rays`]; `Auto` is resolved here, by shape count.
    pub fn set_ray_caster(&mut self, caster: RayCaster) {
        self.caster = match caster {
            RayCaster::Auto if self.targets.len() <= AUTO_BRUTE_FORCE_MAX_SHAPES => {
                RayCaster::BruteForce
            }
            RayCaster::Auto => RayCaster::QueryPipeline,
            c => c,
        };
        if self.caster == RayCaster::QueryPipeline {
            // The BVH may lag behind the colliders (see `update_scene`).
            self.detect_collisions();
        }
    }

    /// The caster [`World::cast_rays`] uses (`BruteForce` or `QueryPipeline`, never `Auto`).
    pub fn ray_caster(&self) -> RayCaster {
        self.caster
    }

    /// The rapier rigid bodies: the room (fixed), one kinematic body per moving cylinder, the
    /// robot's (kinematic).
    pub fn bodies(&self) -> &RigidBodySet {
        &self.bodies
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

    /// What the brute-force LIDAR sees: walls then obstacles.
    pub fn targets(&self) -> &[RayTarget] {
        &self.targets
    }

    /// Current centre of obstacle `i` (m), scenario order.
    pub fn obstacle_position(&self, i: usize) -> [f32; 2] {
        let p = self.colliders[self.obstacles[i].collider].translation();
        [p.x, p.y]
    }

    /// Number of obstacles.
    pub fn n_obstacles(&self) -> usize {
        self.obstacles.len()
    }

    /// Radius of obstacle `i` (m).
    pub fn obstacle_radius(&self, i: usize) -> f32 {
        self.obstacles[i].radius
    }

    /// Current velocity of obstacle `i` (m/s): zero, the orbit's tangent, or a walker's heading at
    /// its speed.
    pub fn obstacle_velocity(&self, i: usize) -> [f32; 2] {
        let o = &self.obstacles[i];
        match o.motion {
            Motion::Static => [0.0, 0.0],
            Motion::Orbit {
                center,
                angular_speed,
            } => {
                let p = self.obstacle_position(i);
                let (dx, dy) = (p[0] - center[0], p[1] - center[1]);
                [-angular_speed * dy, angular_speed * dx]
            }
            Motion::RandomWalk { speed, .. } => {
                let v = heading_velocity(o.heading, speed);
                [v.x, v.y]
            }
            Motion::Pedestrian { .. } => [o.velocity.x, o.velocity.y],
        }
    }

    /// Where obstacle `i` will be `ahead` seconds from now (m), as far as its state tells: exact
    /// for static cylinders and orbits (closed form, like [`World::advance`]); a random walker
    /// goes straight on at its current velocity (its next turns and bounces are not known yet).
    /// For the oracle controller (`baseline`), which may read the world's true state.
    pub fn predict_obstacle(&self, i: usize, ahead: f32) -> [f32; 2] {
        let p = self.obstacle_position(i);
        match self.obstacles[i].motion {
            Motion::Static => p,
            Motion::Orbit {
                center,
                angular_speed,
            } => {
                let (s, c) = (angular_speed * ahead).sin_cos();
                let (dx, dy) = (p[0] - center[0], p[1] - center[1]);
                [center[0] + c * dx - s * dy, center[1] + s * dx + c * dy]
            }
            Motion::RandomWalk { .. } | Motion::Pedestrian { .. } => {
                let v = self.obstacle_velocity(i);
                [p[0] + v[0] * ahead, p[1] + v[1] * ahead]
            }
        }
    }

    /// Puts the obstacles back at their start positions; random walkers draw a heading and a turn time.
    pub fn reset(&mut self, rng: &mut impl rand::Rng) {
        for o in &mut self.obstacles {
            let Some(body) = o.body else { continue };
            self.bodies[body].set_translation(Vec2::new(o.start[0], o.start[1]), false);
            if let Motion::RandomWalk { turn_interval, .. } = o.motion {
                o.heading = rng.random_range(0.0..TAU);
                o.time_to_turn = draw_interval(rng, turn_interval);
            }
            if let Motion::Pedestrian { .. } = o.motion {
                o.goal = self.pedestrians.draw_goal(rng);
                o.velocity = Vec2::ZERO;
            }
        }
        self.robot_before = None;
        if self.any_mover {
            self.update_scene();
            self.sync_targets();
        }
    }

    /// Moves the obstacles to simulated time `time` (s since reset), `dt` (s) after the last call.
    ///
    /// Orbits are evaluated in closed form at `time` (no drift); random walks advance by `dt`,
    /// then bounce off what they touch (module docs).
    pub fn advance(&mut self, time: f64, dt: f32, rng: &mut impl rand::Rng) {
        if !self.any_mover {
            return;
        }
        if self.pedestrians.any() {
            self.walk_pedestrians(dt, rng);
        }
        for o in &mut self.obstacles {
            let Some(body) = o.body else { continue };
            let body = &mut self.bodies[body];
            let pos = match o.motion {
                Motion::Static => continue,
                Motion::Orbit {
                    center,
                    angular_speed,
                } => {
                    let a = angular_speed as f64 * time;
                    let (s, c) = a.sin_cos();
                    let (dx, dy) = (
                        (o.start[0] - center[0]) as f64,
                        (o.start[1] - center[1]) as f64,
                    );
                    Vec2::new(
                        (center[0] as f64 + c * dx - s * dy) as f32,
                        (center[1] as f64 + s * dx + c * dy) as f32,
                    )
                }
                Motion::RandomWalk {
                    speed,
                    turn_interval,
                } => {
                    o.time_to_turn -= dt;
                    while o.time_to_turn <= 0.0 {
                        o.heading = rng.random_range(0.0..TAU);
                        o.time_to_turn += draw_interval(rng, turn_interval);
                    }
                    body.translation() + heading_velocity(o.heading, speed) * dt
                }
                Motion::Pedestrian { .. } => body.translation() + o.velocity * dt,
            };
            body.set_translation(pos, false);
        }
        self.update_scene();
        if self.any_walker && self.bounce_walkers() {
            self.detect_collisions();
        }
        self.sync_targets();
    }

    /// Carries the bodies' moves to their colliders, and to the broad and narrow phases when
    /// something reads them: random walkers' bounces, or the query-pipeline LIDAR.
    fn update_scene(&mut self) {
        if self.any_walker || self.caster == RayCaster::QueryPipeline {
            self.detect_collisions();
        } else {
            self.bodies
                .propagate_modified_body_positions_to_colliders(&mut self.colliders);
        }
    }

    /// One step of rapier's collision pipeline: the bodies' moves reach their colliders, the
    /// broad phase's BVH and the narrow phase's contact manifolds.
    fn detect_collisions(&mut self) {
        self.pipeline.0.step(
            0.0,
            &mut self.islands,
            &mut self.broad_phase,
            &mut self.narrow_phase,
            &mut self.bodies,
            &mut self.colliders,
            &(),
            &(),
        );
    }

    /// Pushes every random walker out of what it penetrates and mirrors its velocity (module
    /// docs). Returns whether any walker moved.
    fn bounce_walkers(&mut self) -> bool {
        let mut moved = false;
        for i in 0..self.obstacles.len() {
            let o = &self.obstacles[i];
            let Some(body) = o.body.filter(|_| bounces(&o.motion)) else {
                continue;
            };
            let me = o.collider;
            self.contacts.clear();
            for pair in self.narrow_phase.contact_pairs_with(me) {
                let (other, flip) = if pair.collider1 == me {
                    (pair.collider2, 1.0)
                } else {
                    (pair.collider1, -1.0)
                };
                let walker = match self.colliders[other].user_data {
                    0 => false,
                    k => bounces(&self.obstacles[k as usize - 1].motion),
                };
                for m in pair.manifolds() {
                    if let Some(deepest) = m.find_deepest_contact()
                        && deepest.dist <= 0.0
                    {
                        let index = other.into_raw_parts().0;
                        self.contacts
                            .push((index, m.data.normal * flip, deepest.dist, walker));
                    }
                }
            }
            let mut vel = match o.motion {
                Motion::RandomWalk { speed, .. } => heading_velocity(o.heading, speed),
                _ => o.velocity,
            };
            let mut pos = self.bodies[body].translation();
            if !self.contacts.is_empty() {
                self.contacts.sort_by_key(|c| c.0);
                for &(_, n, dist, walker) in &self.contacts {
                    // Push out of the penetration (half of it against another walker).
                    pos += n * if walker { 0.5 * dist } else { dist };
                    let vn = vel.dot(n);
                    if vn > 0.0 {
                        vel -= n * (2.0 * vn); // mirror reflection
                    }
                }
                self.bodies[body].set_translation(pos, false);
                moved = true;
            }
            match self.obstacles[i].motion {
                Motion::RandomWalk { .. } => self.obstacles[i].heading = vel.y.atan2(vel.x),
                _ => self.obstacles[i].velocity = vel,
            }
        }
        moved
    }

    /// The pedestrians' velocities for the next period (ORCA, all from the same instant), and
    /// new goals for those at theirs.
    fn walk_pedestrians(&mut self, dt: f32, rng: &mut impl rand::Rng) {
        let robot = self.bodies[self.robot_body].translation();
        let robot_velocity = match self.robot_before {
            Some(before) => (robot - before) / dt,
            None => Vec2::ZERO,
        };
        self.robot_before = Some(robot);
        let positions: Vec<[f32; 2]> = (0..self.obstacles.len())
            .map(|i| self.obstacle_position(i))
            .collect();
        let velocities: Vec<[f32; 2]> = (0..self.obstacles.len())
            .map(|i| self.obstacle_velocity(i))
            .collect();
        let discs: Vec<crate::pedestrians::Disc> = self
            .obstacles
            .iter()
            .zip(positions.iter().zip(&velocities))
            .map(|(o, (&p, &v))| crate::pedestrians::Disc {
                position: p,
                velocity: v,
                radius: o.radius,
                walks: matches!(o.motion, Motion::Pedestrian { .. }),
            })
            .collect();
        let robot_disc = crate::pedestrians::Disc {
            position: [robot.x, robot.y],
            velocity: [robot_velocity.x, robot_velocity.y],
            radius: self.robot_radius + crate::pedestrians::ROBOT_COMFORT,
            walks: false,
        };
        for (i, (o, here)) in self.obstacles.iter_mut().zip(&positions).enumerate() {
            let Motion::Pedestrian { speed, sees_robot } = o.motion else {
                continue;
            };
            if (here[0] - o.goal[0]).hypot(here[1] - o.goal[1]) < crate::pedestrians::GOAL_REACHED {
                o.goal = self.pedestrians.draw_goal(rng);
            }
            let v = self.pedestrians.velocity(
                i,
                &discs,
                sees_robot.then_some(&robot_disc),
                o.goal,
                speed,
                dt,
            );
            o.velocity = Vec2::new(v[0], v[1]);
        }
        // Where ORCA alone would leave them overlapping (it avoids over a horizon, not exactly),
        // the positions are projected apart; the period's velocity is what gets them there.
        let mut next: Vec<[f32; 2]> = (0..self.obstacles.len())
            .map(|i| {
                let v = self.obstacles[i].velocity;
                [positions[i][0] + v.x * dt, positions[i][1] + v.y * dt]
            })
            .collect();
        self.pedestrians.separate(&discs, &mut next);
        for (i, o) in self.obstacles.iter_mut().enumerate() {
            if matches!(o.motion, Motion::Pedestrian { .. }) {
                o.velocity = Vec2::new(
                    (next[i][0] - positions[i][0]) / dt,
                    (next[i][1] - positions[i][1]) / dt,
                );
            }
        }
    }

    /// Copies the moving obstacles' collider poses into their ray targets.
    fn sync_targets(&mut self) {
        for o in &self.obstacles {
            if o.body.is_some() {
                self.targets[o.target].pose = *self.colliders[o.collider].position();
            }
        }
    }

    /// Moves the robot's body and its (disabled) collider, kept for queries and pictures; the LIDAR
    /// and the walkers do not see it.
    pub fn set_robot_pose(&mut self, pose: Pose) {
        self.bodies[self.robot_body]
            .set_position(Pose2::new(Vec2::new(pose.x, pose.y), pose.yaw), false);
        self.bodies
            .propagate_modified_body_positions_to_colliders(&mut self.colliders);
    }

    /// True range (m) of each ray from `pose` to the nearest shape, or `range_max` where nothing is
    /// hit closer than `range_max` (no return). No noise; hits are at least [`MIN_HIT`]. Uses the
    /// world's caster ([`World::set_ray_caster`]).
    pub fn cast_rays(&self, pose: Pose, range_max: f32, out: &mut [f32; N_RAYS]) -> [bool; N_RAYS] {
        let (s, c) = pose.yaw.sin_cos();
        let origin = Vec2::new(pose.x, pose.y);
        let ray =
            |d: &[f32; 2]| Ray::new(origin, Vec2::new(c * d[0] - s * d[1], s * d[0] + c * d[1]));
        let mut hit = [false; N_RAYS];
        if self.caster == RayCaster::BruteForce {
            for (i, d) in self.ray_dirs.iter().enumerate() {
                let ray = ray(d);
                let mut best = range_max;
                for t in &self.targets {
                    // Bounding-circle cull: skip a shape whose circle lies behind the ray, beside
                    // it, or beyond the best hit so far. Conservative, so the result is the same.
                    let v = t.pose.translation - origin;
                    let along = v.dot(ray.dir);
                    let beside2 = v.length_squared() - along * along;
                    if along + t.bound < 0.0
                        || beside2 > t.bound * t.bound
                        || along - t.bound > best
                    {
                        continue;
                    }
                    if let Some(toi) = t.cast(&ray, best) {
                        best = toi;
                    }
                }
                // Like the query pipeline's, a hit must be closer than `range_max`.
                hit[i] = best < range_max;
                out[i] = if hit[i] { best.max(MIN_HIT) } else { range_max };
            }
        } else {
            let query = self.broad_phase.as_query_pipeline(
                self.narrow_phase.query_dispatcher(),
                &self.bodies,
                &self.colliders,
                QueryFilter::new().exclude_collider(self.robot_handle),
            );
            for (i, d) in self.ray_dirs.iter().enumerate() {
                // `cast_ray` reports only hits closer than `range_max`.
                match query.cast_ray(&ray(d), range_max, true) {
                    Some((_, toi)) => {
                        hit[i] = true;
                        out[i] = toi.max(MIN_HIT);
                    }
                    None => out[i] = range_max,
                }
            }
        }
        hit
    }

    /// Casts the beams of a real LIDAR (docs/SPEC.md section 22): beam `k` along `dirs[k]` (unit,
    /// robot frame; evenly spaced counter-clockwise, as `sensor::beam_directions` makes them),
    /// from the robot's centre, to `range_max`. `out[k]` is the nearest hit (at least
    /// [`MIN_HIT`]) or `range_max`; `hit[k]` says which. Same ranges, bit for bit, as
    /// [`World::cast_beams_brute_force`]: a shape is cast only on the beams that point into the
    /// angle it fills as seen from the robot (its bounding circle's for a ball, its corners' for
    /// a cuboid, widened by one beam each side), and a beam outside that angle cannot hit it. A
    /// scan of 360 beams then costs about one cast per beam per wall it faces. The casts are
    /// [`BeamTarget`]'s closed forms, not parry's (a third of the step's time with parry's).
    pub fn cast_beams(
        &self,
        pose: Pose,
        dirs: &[[f32; 2]],
        range_max: f32,
        out: &mut [f32],
        hit: &mut [bool],
    ) {
        let n = dirs.len();
        assert!(
            n > 0 && out.len() == n && hit.len() == n,
            "one range and flag per beam"
        );
        out.fill(range_max);
        hit.fill(false);
        let origin = Vec2::new(pose.x, pose.y);
        let increment = TAU / n as f32;
        // World direction of beam 0 (the beams are evenly spaced counter-clockwise from it).
        let first = pose.yaw + dirs[0][1].atan2(dirs[0][0]);
        for t in &self.targets {
            let rel = t.pose.translation - origin;
            let dist = rel.length();
            if dist - t.bound > range_max {
                continue;
            }
            // The shape's angle as seen from the robot: [centre + lo, centre + hi] (rad).
            let centre = rel.y.atan2(rel.x);
            let span = match &t.shape {
                TargetShape::Ball(b) if dist > b.radius => {
                    let half = (b.radius / dist).asin();
                    Some((-half, half))
                }
                TargetShape::Cuboid(q)
                    if !q.contains_local_point(t.pose.inverse_transform_point(origin)) =>
                {
                    let h = q.half_extents;
                    let (mut lo, mut hi) = (0.0f32, 0.0f32);
                    for corner in [
                        Vec2::new(h.x, h.y),
                        Vec2::new(-h.x, h.y),
                        Vec2::new(-h.x, -h.y),
                        Vec2::new(h.x, -h.y),
                    ] {
                        let v = t.pose.transform_point(corner) - origin;
                        // Outside a convex shape, every corner lies within half a turn of the
                        // centre's direction, so this difference needs no further wrapping.
                        let a = wrap_pi(v.y.atan2(v.x) - centre);
                        lo = lo.min(a);
                        hi = hi.max(a);
                    }
                    Some((lo, hi))
                }
                // The robot is inside the shape's circle or box: every beam.
                _ => None,
            };
            let (k0, count) = match span {
                Some((lo, hi)) => {
                    let start = wrap_pi(centre + lo - first) / increment;
                    let k0 = start.floor() as i64 - 1;
                    let k1 = (start + (hi - lo) / increment).ceil() as i64 + 1;
                    (
                        k0.rem_euclid(n as i64) as usize,
                        ((k1 - k0 + 1) as usize).min(n),
                    )
                }
                None => (0, n),
            };
            let target = BeamTarget::new(t, pose);
            let mut k = k0;
            for _ in 0..count {
                keep_hit(
                    target.cast(dirs[k], out[k]),
                    range_max,
                    &mut out[k],
                    &mut hit[k],
                );
                k += 1;
                if k == n {
                    k = 0;
                }
            }
        }
    }

    /// [`World::cast_beams`] by casting every beam on every shape: its reference, for tests and
    /// benchmarks.
    pub fn cast_beams_brute_force(
        &self,
        pose: Pose,
        dirs: &[[f32; 2]],
        range_max: f32,
        out: &mut [f32],
        hit: &mut [bool],
    ) {
        out.fill(range_max);
        hit.fill(false);
        for t in &self.targets {
            let target = BeamTarget::new(t, pose);
            for (k, &d) in dirs.iter().enumerate() {
                keep_hit(target.cast(d, out[k]), range_max, &mut out[k], &mut hit[k]);
            }
        }
    }

    /// Distance (m) from the robot's centre at `pose` to the nearest shape (0 inside one): the
    /// true `d_o` that a real sensor's faults cannot change (docs/SPEC.md section 22).
    pub fn nearest_shape_distance(&self, pose: Pose) -> f32 {
        let p = Vec2::new(pose.x, pose.y);
        self.targets
            .iter()
            .map(|t| {
                let local = t.pose.inverse_transform_point(p);
                match &t.shape {
                    TargetShape::Ball(b) => b.distance_to_local_point(local, true),
                    TargetShape::Cuboid(q) => q.distance_to_local_point(local, true),
                }
            })
            .fold(f32::INFINITY, f32::min)
    }

    /// Distance (m) from the robot's disc at `pose` to the nearest shape; negative or zero when
    /// they overlap. For checks and tests, not the hot path.
    pub fn robot_clearance(&self, pose: Pose) -> f32 {
        self.disc_clearance([pose.x, pose.y], self.robot_radius, usize::MAX)
    }

    /// Distance (m) from obstacle `i` to the nearest other shape (walls and obstacles); negative
    /// when they overlap. For checks and tests.
    pub fn obstacle_clearance(&self, i: usize) -> f32 {
        let o = &self.obstacles[i];
        self.disc_clearance(self.obstacle_position(i), o.radius, o.target)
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

/// Whether an obstacle of this motion is pushed out of what it touches (random walkers and
/// pedestrians; module docs).
fn bounces(motion: &Motion) -> bool {
    matches!(
        motion,
        Motion::RandomWalk { .. } | Motion::Pedestrian { .. }
    )
}

/// Velocity (m/s) of a walker at `speed` along `heading` (rad).
fn heading_velocity(heading: f32, speed: f32) -> Vec2 {
    let (s, c) = heading.sin_cos();
    Vec2::new(c * speed, s * speed)
}

fn draw_interval(rng: &mut impl rand::Rng, [a, b]: [f32; 2]) -> f32 {
    if b > a { rng.random_range(a..b) } else { a }
}

/// A beam's cast result into its range and flag: like the query pipeline's, a hit must be
/// closer than `range_max` (the cast already kept it within the beam's best so far).
#[inline]
fn keep_hit(toi: Option<f32>, range_max: f32, range: &mut f32, hit: &mut bool) {
    if let Some(toi) = toi
        && toi < range_max
    {
        *range = toi.max(MIN_HIT);
        *hit = true;
    }
}

/// `a` wrapped to [-pi, pi).
fn wrap_pi(a: f32) -> f32 {
    (a + core::f32::consts::PI).rem_euclid(TAU) - core::f32::consts::PI
}
