//! Worlds drawn at random (docs/SPEC.md section 23): a scenario whose every episode draws its room
//! from ranges, so that a policy meets a new world each episode. The draw follows from the
//! episode's seed alone ([`DrawnWorlds::draw`]), and every world it gives is valid:
//! - a rectangular room of four walls, its inner width and depth drawn from `room`;
//! - the robot's start drawn inside it, at least `clearance` from every shape (and from every
//!   orbit's path);
//! - static boxes and cylinders, orbiting and random-walk cylinders, their counts, sizes and
//!   speeds drawn from their ranges, placed by rejection so that no two shapes (or orbit paths)
//!   come within `clearance` of each other or of the walls; an item that finds no place in
//!   [`PLACEMENT_TRIES`] draws is left out (the count is then below its range: it says so in the
//!   world's description);
//! - goals: every point of a `goal_spacing` grid at least `goal_clearance` from the walls and
//!   static shapes and off the orbits' paths, that the robot can reach from its start (a flood
//!   fill over 5 cm cells, each shape grown by the robot's radius and 2 cm), drawn as a goal list
//!   (never the same goal twice running).
//!
//! The draw uses its own generator, seeded from the episode seed, so the environment's own draws
//! (noise, goals, walkers) are those of a world built by hand.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::scenario::{GoalRule, Motion, Obstacle, RobotStart, Scenario, Wall, wall_distance};
use policy_core::state::Pose;

/// Draws of a world before one with goals is taken (see [`DrawnWorlds::draw`]).
pub const REDRAWS: u32 = 16;
/// Draws per item before it is left out.
pub const PLACEMENT_TRIES: u32 = 200;
/// Cell of the reachability flood fill (m).
pub const REACH_CELL: f32 = 0.05;
/// The robot radius a scenario file's first world is drawn for (m): the Burger's, docs/SPEC.md
/// section 1 (`Env::reset` draws each episode's for `EnvParams::robot_radius`).
pub const DEFAULT_ROBOT_RADIUS: f32 = 0.105;
/// Thickness of the drawn room's walls (m): the builtin scenarios'.
pub const WALL_THICKNESS: f32 = 0.15;

pub use crate::scenario::{Count, DrawnWorlds, Span};

/// A placed shape, for the overlap tests: a disc (centre, radius) or a ring swept by an orbiting
/// cylinder (centre, orbit radius, cylinder radius).
#[derive(Clone, Copy, Debug)]
enum Footprint {
    Disc([f32; 2], f32),
    Ring([f32; 2], f32, f32),
}

impl Footprint {
    /// Least distance from `p` to the footprint (0 inside it).
    fn distance(&self, p: [f32; 2]) -> f32 {
        match *self {
            Self::Disc(c, r) => (dist(p, c) - r).max(0.0),
            Self::Ring(c, orbit, r) => ((dist(p, c) - orbit).abs() - r).max(0.0),
        }
    }

    /// Whether two footprints come within `gap` of each other.
    fn near(&self, other: &Self, gap: f32) -> bool {
        match (*self, *other) {
            (Self::Disc(a, ra), Self::Disc(b, rb)) => dist(a, b) < ra + rb + gap,
            (Self::Disc(p, r), ring @ Self::Ring(..))
            | (ring @ Self::Ring(..), Self::Disc(p, r)) => ring.distance(p) < r + gap,
            (Self::Ring(a, oa, ra), Self::Ring(b, ob, rb)) => {
                // Apart: each outside the other, or one wholly inside the other's hole.
                let d = dist(a, b);
                let apart = d >= oa + ra + ob + rb + gap
                    || d + ob + rb + gap <= oa - ra
                    || d + oa + ra + gap <= ob - rb;
                !apart
            }
        }
    }
}

fn dist(a: [f32; 2], b: [f32; 2]) -> f32 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

fn draw_span(rng: &mut ChaCha8Rng, [lo, hi]: Span) -> f32 {
    if hi > lo {
        rng.random_range(lo..=hi)
    } else {
        lo
    }
}

fn draw_count(rng: &mut ChaCha8Rng, [lo, hi]: Count) -> u32 {
    if hi > lo {
        rng.random_range(lo..=hi)
    } else {
        lo
    }
}

/// The drawn room's inside: half its inner width and depth (m), centred on the origin.
#[derive(Clone, Copy, Debug)]
struct Room {
    hx: f32,
    hy: f32,
}

impl Room {
    /// A point drawn uniformly inside the room by `margin`; `None` (and nothing drawn) when the
    /// room is no wider than twice the margin.
    fn inside(self, rng: &mut ChaCha8Rng, margin: f32) -> Option<[f32; 2]> {
        let (mx, my) = (self.hx - margin, self.hy - margin);
        (mx > 0.0 && my > 0.0).then(|| [rng.random_range(-mx..=mx), rng.random_range(-my..=my)])
    }

    /// The four walls, [`WALL_THICKNESS`] thick, around the `width` x `depth` inside.
    fn walls(self, width: f32, depth: f32) -> Vec<Wall> {
        let (hx, hy) = (self.hx, self.hy);
        let t = WALL_THICKNESS;
        vec![
            Wall {
                center: [0.0, hy + 0.5 * t],
                size: [width + 2.0 * t, t],
                yaw: 0.0,
            },
            Wall {
                center: [0.0, -hy - 0.5 * t],
                size: [width + 2.0 * t, t],
                yaw: 0.0,
            },
            Wall {
                center: [hx + 0.5 * t, 0.0],
                size: [depth + 2.0 * t, t],
                yaw: core::f32::consts::FRAC_PI_2,
            },
            Wall {
                center: [-hx - 0.5 * t, 0.0],
                size: [depth + 2.0 * t, t],
                yaw: core::f32::consts::FRAC_PI_2,
            },
        ]
    }
}

/// The placing by rejection of one draw: the footprints placed so far (the robot's start first)
/// and the items that found no place.
struct Placement {
    room: Room,
    /// Least distance between any two footprints (m): `DrawnWorlds::clearance`.
    gap: f32,
    placed: Vec<Footprint>,
    missing: u32,
}

impl Placement {
    /// Draws a footprint with `make` up to [`PLACEMENT_TRIES`] times (a `None` counts as a try)
    /// and keeps the first one `gap` clear of all placed; `None` counts the item as missing.
    fn place(
        &mut self,
        rng: &mut ChaCha8Rng,
        mut make: impl FnMut(&mut ChaCha8Rng) -> Option<Footprint>,
    ) -> Option<Footprint> {
        for _ in 0..PLACEMENT_TRIES {
            let Some(f) = make(rng) else { continue };
            if self.placed.iter().all(|p| !p.near(&f, self.gap)) {
                self.placed.push(f);
                return Some(f);
            }
        }
        self.missing += 1;
        None
    }

    /// The centre of a disc of `radius` placed inside the room.
    fn place_disc(&mut self, rng: &mut ChaCha8Rng, radius: f32) -> Option<[f32; 2]> {
        let (room, gap) = (self.room, self.gap);
        match self.place(rng, |rng| {
            room.inside(rng, radius + gap)
                .map(|c| Footprint::Disc(c, radius))
        }) {
            Some(Footprint::Disc(center, _)) => Some(center),
            _ => None,
        }
    }

    /// The centre of the ring swept by a cylinder of `radius` on an orbit of radius `orbit`,
    /// placed inside the room.
    fn place_ring(&mut self, rng: &mut ChaCha8Rng, orbit: f32, radius: f32) -> Option<[f32; 2]> {
        let (room, gap) = (self.room, self.gap);
        match self.place(rng, |rng| {
            room.inside(rng, orbit + radius + gap)
                .map(|c| Footprint::Ring(c, orbit, radius))
        }) {
            Some(Footprint::Ring(center, ..)) => Some(center),
            _ => None,
        }
    }
}

/// The seed of the draw of episode seed `seed` (a stream apart from the environment's).
fn draw_seed(seed: u64) -> u64 {
    policy_core::splitmix::mix64(seed ^ 0x0D7A_3E00_D8A3_0001)
}

impl DrawnWorlds {
    /// The world of episode seed `seed` for a robot of radius `robot_radius` (m): a concrete
    /// scenario named `name`, with `completion_goals`. A draw with fewer than two goal points
    /// (the items walled the start in) is drawn again from the next stream, up to
    /// [`REDRAWS`] times.
    pub fn draw(
        &self,
        seed: u64,
        robot_radius: f32,
        name: &str,
        completion_goals: u32,
    ) -> Scenario {
        let mut world = self.draw_once(draw_seed(seed), seed, robot_radius, name, completion_goals);
        for k in 1..REDRAWS {
            if let GoalRule::List { x, .. } = &world.goals
                && x.len() >= 2
            {
                break;
            }
            let stream = draw_seed(seed).wrapping_add(k as u64);
            world = self.draw_once(stream, seed, robot_radius, name, completion_goals);
        }
        world
    }

    /// One draw of the world from generator stream `stream`: the room, the start, the items in a
    /// fixed order (boxes, cylinders, orbiters, walkers, pedestrians), then the goals. Every
    /// draw of `rng` happens in this order, so a stream always gives the same world.
    fn draw_once(
        &self,
        stream: u64,
        seed: u64,
        robot_radius: f32,
        name: &str,
        completion_goals: u32,
    ) -> Scenario {
        let mut rng = ChaCha8Rng::seed_from_u64(stream);
        let width = draw_span(&mut rng, self.room);
        let depth = draw_span(&mut rng, self.room);
        let room = Room {
            hx: 0.5 * width,
            hy: 0.5 * depth,
        };
        let start_xy = room
            .inside(&mut rng, robot_radius + self.clearance)
            .unwrap_or([0.0, 0.0]);
        let start = Pose {
            x: start_xy[0],
            y: start_xy[1],
            yaw: rng.random_range(-core::f32::consts::PI..core::f32::consts::PI),
        };
        let mut placement = Placement {
            room,
            gap: self.clearance,
            placed: vec![Footprint::Disc(start_xy, robot_radius)],
            missing: 0,
        };
        let boxes = self.place_boxes(&mut rng, &mut placement);
        let mut obstacles = self.place_cylinders(&mut rng, &mut placement);
        obstacles.extend(self.place_orbiters(&mut rng, &mut placement));
        obstacles.extend(self.place_walkers(&mut rng, &mut placement));
        obstacles.extend(self.place_pedestrians(&mut rng, &mut placement));
        let goals = self.goal_points(
            &boxes,
            &obstacles,
            (room.hx, room.hy),
            start_xy,
            robot_radius,
        );
        let (x, y): (Vec<f32>, Vec<f32>) = goals.iter().map(|p| (p[0], p[1])).unzip();
        let first_index = if x.is_empty() {
            0
        } else {
            rng.random_range(0..x.len())
        };
        let missing = placement.missing;
        let description = format!(
            "drawn world of seed {seed}: {width:.2} x {depth:.2} m, {} boxes, {} cylinders, {} \
             goal points{}",
            boxes.len(),
            obstacles.len(),
            x.len(),
            if missing > 0 {
                format!(", {missing} items found no place")
            } else {
                String::new()
            }
        );
        let mut walls = room.walls(width, depth);
        walls.extend(boxes);
        Scenario {
            name: name.to_owned(),
            description,
            robot: RobotStart { start },
            walls,
            obstacles,
            goals: GoalRule::List { x, y, first_index },
            completion_goals,
            drawn: None,
            scan: None,
            drive: None,
        }
    }

    /// The static boxes: each one's size and yaw drawn, then its place (a box is placed as the
    /// disc that bounds it).
    fn place_boxes(&self, rng: &mut ChaCha8Rng, placement: &mut Placement) -> Vec<Wall> {
        let mut boxes = Vec::new();
        for _ in 0..draw_count(rng, self.boxes) {
            let size = [draw_span(rng, self.box_size), draw_span(rng, self.box_size)];
            let yaw = rng.random_range(0.0..core::f32::consts::PI);
            let bound = 0.5 * size[0].hypot(size[1]);
            if let Some(center) = placement.place_disc(rng, bound) {
                boxes.push(Wall { center, size, yaw });
            }
        }
        boxes
    }

    /// The static cylinders: each one's radius drawn, then its place.
    fn place_cylinders(&self, rng: &mut ChaCha8Rng, placement: &mut Placement) -> Vec<Obstacle> {
        let mut cylinders = Vec::new();
        for _ in 0..draw_count(rng, self.cylinders) {
            let radius = draw_span(rng, self.radius);
            if let Some(center) = placement.place_disc(rng, radius) {
                cylinders.push(Obstacle {
                    center,
                    radius,
                    motion: Motion::Static,
                });
            }
        }
        cylinders
    }

    /// The orbiting cylinders: each one's radius, orbit, speed, turning sense and phase drawn,
    /// then the place of its orbit's centre (the ring it sweeps must be clear).
    fn place_orbiters(&self, rng: &mut ChaCha8Rng, placement: &mut Placement) -> Vec<Obstacle> {
        let mut orbiters = Vec::new();
        for _ in 0..draw_count(rng, self.orbiters) {
            let radius = draw_span(rng, self.radius);
            let orbit = draw_span(rng, self.orbit_radius);
            let speed = draw_span(rng, self.orbit_speed);
            let speed = if rng.random::<bool>() { speed } else { -speed };
            let phase = rng.random_range(0.0..core::f32::consts::TAU);
            if let Some(center) = placement.place_ring(rng, orbit, radius) {
                orbiters.push(Obstacle {
                    center: [
                        center[0] + orbit * phase.cos(),
                        center[1] + orbit * phase.sin(),
                    ],
                    radius,
                    motion: Motion::Orbit {
                        center,
                        angular_speed: speed,
                    },
                });
            }
        }
        orbiters
    }

    /// The random-walk cylinders: each one's radius and speed drawn, then its place.
    fn place_walkers(&self, rng: &mut ChaCha8Rng, placement: &mut Placement) -> Vec<Obstacle> {
        let mut walkers = Vec::new();
        for _ in 0..draw_count(rng, self.walkers) {
            let radius = draw_span(rng, self.radius);
            let speed = draw_span(rng, self.walker_speed);
            if let Some(center) = placement.place_disc(rng, radius) {
                walkers.push(Obstacle {
                    center,
                    radius,
                    motion: Motion::RandomWalk {
                        speed,
                        turn_interval: self.turn_interval,
                    },
                });
            }
        }
        walkers
    }

    /// The pedestrians: whether they all see the robot, then each one's radius and speed drawn,
    /// then its place.
    fn place_pedestrians(&self, rng: &mut ChaCha8Rng, placement: &mut Placement) -> Vec<Obstacle> {
        // Drawn last, and nothing drawn when there are none: the worlds of a file without
        // pedestrians are the ones drawn before they existed.
        let mut pedestrians = Vec::new();
        let count = draw_count(rng, self.pedestrians);
        if count > 0 {
            let sees_robot = rng.random::<f32>() >= self.invisible_share;
            for _ in 0..count {
                let radius = draw_span(rng, self.pedestrian_radius);
                let speed = draw_span(rng, self.pedestrian_speed);
                if let Some(center) = placement.place_disc(rng, radius) {
                    pedestrians.push(Obstacle {
                        center,
                        radius,
                        motion: Motion::Pedestrian { speed, sees_robot },
                    });
                }
            }
        }
        pedestrians
    }

    /// The goal points: the grid points clear of walls, static shapes and orbits, that the robot
    /// can reach from `start`.
    fn goal_points(
        &self,
        boxes: &[Wall],
        obstacles: &[Obstacle],
        (hx, hy): (f32, f32),
        start: [f32; 2],
        robot_radius: f32,
    ) -> Vec<[f32; 2]> {
        // Distance from a point to the static world (walls' inner faces, boxes, static
        // cylinders), and to the orbits' paths.
        let static_distance = |p: [f32; 2]| -> f32 {
            let mut d = (hx - p[0].abs()).min(hy - p[1].abs());
            for b in boxes {
                d = d.min(wall_distance(b, p));
            }
            for o in obstacles {
                if let Motion::Static = o.motion {
                    d = d.min(dist(p, o.center) - o.radius);
                }
            }
            d
        };
        let orbit_distance = |p: [f32; 2]| -> f32 {
            obstacles
                .iter()
                .filter_map(|o| match o.motion {
                    Motion::Orbit { center, .. } => {
                        Some((dist(p, center) - dist(o.center, center)).abs() - o.radius)
                    }
                    _ => None,
                })
                .fold(f32::INFINITY, f32::min)
        };
        // The flood fill: cells whose centre is farther than the robot's radius (and 2 cm) from
        // the static world.
        let (nx, ny) = (
            (2.0 * hx / REACH_CELL).ceil() as usize,
            (2.0 * hy / REACH_CELL).ceil() as usize,
        );
        let cell_of = |p: [f32; 2]| -> Option<(usize, usize)> {
            let (i, j) = ((p[0] + hx) / REACH_CELL, (p[1] + hy) / REACH_CELL);
            (i >= 0.0 && j >= 0.0 && (i as usize) < nx && (j as usize) < ny)
                .then_some((i as usize, j as usize))
        };
        let centre = |i: usize, j: usize| {
            [
                -hx + (i as f32 + 0.5) * REACH_CELL,
                -hy + (j as f32 + 0.5) * REACH_CELL,
            ]
        };
        let free: Vec<bool> = (0..nx * ny)
            .map(|k| static_distance(centre(k % nx, k / nx)) > robot_radius + 0.02)
            .collect();
        let mut reached = vec![false; nx * ny];
        if let Some((i, j)) = cell_of(start) {
            let mut stack = vec![(i, j)];
            reached[j * nx + i] = true;
            while let Some((i, j)) = stack.pop() {
                let next = [
                    (i.wrapping_sub(1), j),
                    (i + 1, j),
                    (i, j.wrapping_sub(1)),
                    (i, j + 1),
                ];
                for (a, b) in next {
                    if a < nx && b < ny && free[b * nx + a] && !reached[b * nx + a] {
                        reached[b * nx + a] = true;
                        stack.push((a, b));
                    }
                }
            }
        }
        let spacing = self.goal_spacing;
        let (kx, ky) = ((hx / spacing).floor() as i32, (hy / spacing).floor() as i32);
        let mut points = Vec::new();
        for j in -ky..=ky {
            for i in -kx..=kx {
                let p = [i as f32 * spacing, j as f32 * spacing];
                let ok = static_distance(p) >= self.goal_clearance
                    && orbit_distance(p) >= self.goal_clearance
                    && dist(p, start) >= self.goal_clearance
                    && cell_of(p).is_some_and(|(a, b)| reached[b * nx + a]);
                if ok {
                    points.push(p);
                }
            }
        }
        points
    }
}
