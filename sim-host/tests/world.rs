//! The rapier world: the scene's bodies, both LIDAR casters giving the same scans (every scenario,
//! generated worlds, random worlds), random walkers bounced through the narrow phase, and
//! determinism that does not depend on the contact graph's history.

use policy_core::state::{N_RAYS, Pose};
use proptest::prelude::*;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rapier2d::prelude::RigidBodyType;
use sim_host::bench::generated_scenario;
use sim_host::scenario::BUILTIN;
use sim_host::world::{AUTO_BRUTE_FORCE_MAX_SHAPES, RayCaster, World};
use sim_host::{Env, EnvParams, Motion, Obstacle, Scenario, Wall};

const RANGE_MAX: f32 = 3.5;
const ROBOT_RADIUS: f32 = 0.105;

/// The scan of `world` from `pose` with `caster`: ranges as bits, and the hit flags.
fn scan(
    world: &mut World,
    caster: RayCaster,
    pose: Pose,
    range_max: f32,
) -> ([u32; N_RAYS], [bool; N_RAYS]) {
    world.set_ray_caster(caster);
    let mut ranges = [0.0; N_RAYS];
    let hits = world.cast_rays(pose, range_max, &mut ranges);
    (ranges.map(f32::to_bits), hits)
}

fn random_pose(rng: &mut ChaCha8Rng, scenario: &Scenario) -> Pose {
    let (x0, y0, x1, y1) = scenario.bounds();
    Pose {
        x: rng.random_range(x0..x1),
        y: rng.random_range(y0..y1),
        yaw: rng.random_range(-3.2..3.2),
    }
}

/// A square room of inner half-width `half` (m), no obstacles.
fn room(half: f32) -> Scenario {
    let mut s = Scenario::builtin("static").unwrap();
    let c = half + 0.075;
    let len = 2.0 * half + 0.3;
    s.walls = vec![
        Wall {
            center: [0.0, c],
            size: [len, 0.15],
            yaw: 0.0,
        },
        Wall {
            center: [0.0, -c],
            size: [len, 0.15],
            yaw: 0.0,
        },
        Wall {
            center: [c, 0.0],
            size: [len, 0.15],
            yaw: core::f32::consts::FRAC_PI_2,
        },
        Wall {
            center: [-c, 0.0],
            size: [len, 0.15],
            yaw: core::f32::consts::FRAC_PI_2,
        },
    ];
    s.obstacles.clear();
    s
}

fn walker(center: [f32; 2], radius: f32, turn_every: f32) -> Obstacle {
    Obstacle {
        center,
        radius,
        motion: Motion::RandomWalk {
            speed: 0.1,
            turn_interval: [turn_every, turn_every],
        },
    }
}

#[test]
fn walls_and_static_cylinders_sit_on_a_fixed_body_moving_ones_on_kinematic_bodies() {
    let mut sc = Scenario::builtin("complex").unwrap();
    sc.obstacles.push(Obstacle {
        center: [0.5, 0.5],
        radius: 0.1,
        motion: Motion::Static,
    });
    sc.obstacles.push(Obstacle {
        center: [-0.5, 0.5],
        radius: 0.1,
        motion: Motion::Orbit {
            center: [0.0, 0.0],
            angular_speed: 0.35,
        },
    });
    let mut e = Env::new(sc, EnvParams::default());
    let w = e.world();
    let parent_type = |h: rapier2d::prelude::ColliderHandle| {
        let parent = w.colliders()[h]
            .parent()
            .expect("every collider has a body");
        w.bodies()[parent].body_type()
    };
    for &h in w.wall_handles() {
        assert_eq!(parent_type(h), RigidBodyType::Fixed);
    }
    let types: Vec<_> = w
        .obstacle_handles()
        .iter()
        .map(|&h| parent_type(h))
        .collect();
    use RigidBodyType::{Fixed, KinematicPositionBased as Kinematic};
    assert_eq!(types, [Kinematic, Kinematic, Fixed, Kinematic]);
    assert_eq!(parent_type(w.robot_handle()), Kinematic);
    assert!(
        !w.colliders()[w.robot_handle()].is_enabled(),
        "the robot is seen by nothing"
    );

    // Bodies, colliders and obstacle positions move together; the robot's collider follows it.
    e.reset(4);
    for _ in 0..50 {
        let s = e.step(1);
        let w = e.world();
        for (i, &h) in w.obstacle_handles().iter().enumerate() {
            let c = &w.colliders()[h];
            let p = w.obstacle_position(i);
            assert_eq!([c.translation().x, c.translation().y], p);
            let body = &w.bodies()[c.parent().unwrap()];
            if body.body_type() == Kinematic {
                assert_eq!([body.translation().x, body.translation().y], p);
            }
        }
        let robot = w.colliders()[w.robot_handle()].translation();
        assert_eq!([robot.x, robot.y], [s.obs.pose.x, s.obs.pose.y]);
    }
}

#[test]
fn both_casters_give_identical_scans_in_every_scenario_as_obstacles_move() {
    let mut rng = ChaCha8Rng::seed_from_u64(17);
    let mut worlds: Vec<Scenario> = BUILTIN
        .iter()
        .map(|(n, _)| Scenario::builtin(n).unwrap())
        .collect();
    worlds.extend([16, 64, 150].map(generated_scenario));
    for sc in &worlds {
        let mut w = World::new(sc, ROBOT_RADIUS);
        w.reset(&mut rng);
        let mut hits = 0;
        for k in 1..=200u32 {
            w.advance(k as f64 * 0.2, 0.2, &mut rng);
            for _ in 0..4 {
                let pose = random_pose(&mut rng, sc);
                w.set_robot_pose(pose);
                let brute = scan(&mut w, RayCaster::BruteForce, pose, RANGE_MAX);
                let query = scan(&mut w, RayCaster::QueryPipeline, pose, RANGE_MAX);
                assert_eq!(brute, query, "{} step {k} at {pose:?}", sc.name());
                hits += brute.1.iter().filter(|h| **h).count();
            }
        }
        assert!(hits > 1000, "{}: only {hits} hits", sc.name());
    }
}

#[test]
fn a_hit_must_be_closer_than_range_max_for_both_casters() {
    // A wall whose near face is exactly `RANGE_MAX` ahead reads as no return; a hair closer, a hit.
    for (face, expect_hit) in [(RANGE_MAX, false), (RANGE_MAX - 1e-3, true)] {
        let mut sc = room(5.0);
        sc.walls.push(Wall {
            center: [face + 0.05, 0.0],
            size: [0.1, 1.0],
            yaw: 0.0,
        });
        let mut w = World::new(&sc, ROBOT_RADIUS);
        let pose = Pose::default();
        for caster in [RayCaster::BruteForce, RayCaster::QueryPipeline] {
            let (ranges, hits) = scan(&mut w, caster, pose, RANGE_MAX);
            assert_eq!(hits[0], expect_hit, "{caster:?}, face at {face}");
            let expect = if expect_hit { face } else { RANGE_MAX };
            assert_eq!(f32::from_bits(ranges[0]), expect, "{caster:?}");
        }
    }
}

#[test]
fn auto_takes_the_brute_force_up_to_the_measured_shape_count() {
    // Generated worlds have four walls: n cylinders are n + 4 shapes.
    let t = AUTO_BRUTE_FORCE_MAX_SHAPES;
    for n in [0, 4, 16, t - 5, t - 4, t - 3, 256] {
        let sc = generated_scenario(n);
        let shapes = sc.walls.len() + sc.obstacles.len();
        let w = World::new(&sc, ROBOT_RADIUS);
        let expect = if shapes <= AUTO_BRUTE_FORCE_MAX_SHAPES {
            RayCaster::BruteForce
        } else {
            RayCaster::QueryPipeline
        };
        assert_eq!(w.ray_caster(), expect, "{shapes} shapes");
    }
    // The paper's scenarios are small worlds.
    for name in ["static", "dynamic", "complex"] {
        let w = World::new(&Scenario::builtin(name).unwrap(), ROBOT_RADIUS);
        assert_eq!(w.ray_caster(), RayCaster::BruteForce, "{name}");
    }
}

#[test]
fn a_walker_in_a_square_room_is_mirrored_by_the_walls() {
    // One walker that never turns: every free step is its start velocity with the signs of x and y
    // flipped by the bounces so far, it never sinks into a wall, and both walls' normals bounce it.
    let mut sc = room(1.0);
    sc.obstacles.push(walker([0.3, -0.2], 0.12, 1e6));
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut w = World::new(&sc, ROBOT_RADIUS);
    w.reset(&mut rng);
    let mut prev = w.obstacle_position(0);
    let mut first: Option<[f32; 2]> = None;
    let mut flips = [false; 2];
    let mut free_steps = 0;
    for k in 1..=3000u32 {
        w.advance(k as f64 * 0.2, 0.2, &mut rng);
        let p = w.obstacle_position(0);
        let c = w.obstacle_clearance(0);
        assert!(c > -1e-5, "step {k}: {c} m into a wall at {p:?}");
        let d = [p[0] - prev[0], p[1] - prev[1]];
        prev = p;
        if (d[0].hypot(d[1]) - 0.02).abs() > 1e-5 {
            continue; // a bounce step: part of the move was undone by the push-out
        }
        free_steps += 1;
        let v = *first.get_or_insert(d);
        let sx = if (d[0] - v[0]).abs() < 1e-5 {
            false
        } else {
            assert!((d[0] + v[0]).abs() < 1e-5, "step {k}: {d:?} vs {v:?}");
            true
        };
        let sy = if (d[1] - v[1]).abs() < 1e-5 {
            false
        } else {
            assert!((d[1] + v[1]).abs() < 1e-5, "step {k}: {d:?} vs {v:?}");
            true
        };
        flips[0] |= sx;
        flips[1] |= sy;
    }
    assert!(free_steps > 2500, "{free_steps} free steps");
    assert_eq!(flips, [true, true], "bounced off both x and y walls");
}

#[test]
fn two_walkers_in_a_corridor_cannot_pass_each_other() {
    // Inner width 0.4 m, two discs of 0.24 m: whatever their headings, they bounce off each other.
    let mut sc = room(2.0);
    sc.walls.push(Wall {
        center: [0.0, 0.275],
        size: [4.0, 0.15],
        yaw: 0.0,
    });
    sc.walls.push(Wall {
        center: [0.0, -0.275],
        size: [4.0, 0.15],
        yaw: 0.0,
    });
    sc.obstacles.push(walker([-1.0, 0.0], 0.12, 3.0));
    sc.obstacles.push(walker([1.0, 0.0], 0.12, 3.0));
    for seed in 0..5 {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut w = World::new(&sc, ROBOT_RADIUS);
        w.reset(&mut rng);
        let mut touches = 0;
        for k in 1..=5000u32 {
            w.advance(k as f64 * 0.2, 0.2, &mut rng);
            let (a, b) = (w.obstacle_position(0), w.obstacle_position(1));
            assert!(
                a[0] < b[0],
                "seed {seed} step {k}: passed through each other: {a:?} {b:?}"
            );
            let gap = (b[0] - a[0]).hypot(b[1] - a[1]) - 0.24;
            // At most one period of travel (0.02 m): a walker pushed out of an end wall into the
            // other.
            assert!(gap > -0.021, "seed {seed} step {k}: {gap} m overlap");
            if gap < 1e-3 {
                touches += 1;
            }
        }
        assert!(touches > 5, "seed {seed}: they met only {touches} times");
    }
}

#[test]
fn walkers_move_the_same_after_any_history() {
    // 25 walkers packed in a 2 x 2 m room touch each other and the walls all the time, often
    // several shapes at once. The narrow phase's contact graph depends on what happened before;
    // the bounce must not.
    let mut sc = room(1.0);
    for i in 0..25 {
        let c = |j: usize| (j as f32 - 2.0) * 0.38;
        sc.obstacles.push(walker([c(i % 5), c(i / 5)], 0.15, 2.0));
    }
    let run = |w: &mut World| {
        let mut rng = ChaCha8Rng::seed_from_u64(99);
        w.reset(&mut rng);
        let mut out = Vec::new();
        for k in 1..=500u32 {
            w.advance(k as f64 * 0.2, 0.2, &mut rng);
            out.extend((0..w.n_obstacles()).map(|i| w.obstacle_position(i).map(f32::to_bits)));
        }
        out
    };
    let mut fresh = World::new(&sc, ROBOT_RADIUS);
    let expect = run(&mut fresh);
    let mut used = World::new(&sc, ROBOT_RADIUS);
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    used.reset(&mut rng);
    for k in 1..=700u32 {
        used.advance(k as f64 * 0.2, 0.2, &mut rng);
    }
    assert_eq!(run(&mut used), expect);
    assert_eq!(run(&mut fresh.clone()), expect, "a clone");
}

fn random_world() -> impl Strategy<Value = Scenario> {
    let wall = (
        -4.0f32..4.0,
        -4.0f32..4.0,
        0.05f32..3.0,
        0.05f32..1.0,
        -3.2f32..3.2,
    )
        .prop_map(|(x, y, l, t, yaw)| Wall {
            center: [x, y],
            size: [l, t],
            yaw,
        });
    let cylinder = (-4.0f32..4.0, -4.0f32..4.0, 0.05f32..0.5).prop_map(|(x, y, r)| Obstacle {
        center: [x, y],
        radius: r,
        motion: Motion::Static,
    });
    (
        prop::collection::vec(wall, 0..12),
        prop::collection::vec(cylinder, 0..40),
    )
        .prop_map(|(walls, obstacles)| {
            let mut s = Scenario::builtin("static").unwrap();
            s.walls = walls;
            s.obstacles = obstacles;
            s
        })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    /// Random walls and cylinders (overlapping ones, and the robot inside one, included): both
    /// casters give the same ranges, bit for bit, and the same hits.
    #[test]
    fn both_casters_agree_on_random_worlds(
        sc in random_world(),
        x in -4.5f32..4.5, y in -4.5f32..4.5, yaw in -3.2f32..3.2,
        range_max in 0.5f32..6.0,
    ) {
        let mut w = World::new(&sc, ROBOT_RADIUS);
        let pose = Pose { x, y, yaw };
        let brute = scan(&mut w, RayCaster::BruteForce, pose, range_max);
        let query = scan(&mut w, RayCaster::QueryPipeline, pose, range_max);
        prop_assert_eq!(brute, query);
    }
}
