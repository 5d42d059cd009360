//! The environment against docs/SPEC.md sections 1-5: geometry, collision, moving obstacles, goal
//! rules, reward, episode flow, determinism.

use policy_core::action::{RobotLimits, WheelCommand};
use policy_core::state::{IDX_GOAL_BEARING, IDX_GOAL_DISTANCE, IDX_MIN_INDEX, IDX_MIN_RANGE, Pose};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sim_host::goals::grid_accepts;
use sim_host::reward::{distance_rate, yaw_reward};
use sim_host::scenario::BUILTIN;
use sim_host::{Env, EnvParams, Scenario, Step, VecEnv, integrate_unicycle};

/// Stop: any index outside the action table.
const STOP: usize = 99;

fn quiet() -> EnvParams {
    EnvParams {
        scan: sim_host::ScanModel {
            noise_sd: 0.0,
            ..sim_host::ScanModel::PAPER
        },
        ..EnvParams::default()
    }
}

fn env(name: &str, params: EnvParams) -> Env {
    Env::new(Scenario::builtin(name).unwrap(), params)
}

fn close(a: f32, b: f32, tol: f32) -> bool {
    (a - b).abs() <= tol
}

/// Range along a ray from `o` with direction angle `a` to a circle (centre `c`, radius `r`).
fn ray_circle(o: (f32, f32), a: f32, c: (f32, f32), r: f32) -> Option<f32> {
    let (dx, dy) = (a.cos() as f64, a.sin() as f64);
    let (fx, fy) = ((o.0 - c.0) as f64, (o.1 - c.1) as f64);
    let b = fx * dx + fy * dy;
    let q = fx * fx + fy * fy - (r as f64).powi(2);
    let disc = b * b - q;
    (disc >= 0.0)
        .then(|| (-b - disc.sqrt()) as f32)
        .filter(|t| *t >= 0.0)
}

#[test]
fn known_pose_reads_known_wall_and_cylinder_distances() {
    let mut e = env("static", quiet());
    let obs = e.set_pose(Pose {
        x: 0.0,
        y: 0.0,
        yaw: 0.0,
    });
    let r = obs.ranges;
    // Inner faces of the walls at +-1.85; ray i at i * 15 deg counter-clockwise from the heading.
    assert!(close(r[0], 1.85, 1e-5), "ahead {}", r[0]);
    assert!(close(r[6], 1.85, 1e-5), "left {}", r[6]);
    assert!(close(r[12], 1.85, 1e-5), "behind {}", r[12]);
    assert!(close(r[18], 1.85, 1e-5), "right {}", r[18]);
    assert!(
        close(r[1], 1.85 / 15f32.to_radians().cos(), 1e-5),
        "15 deg {}",
        r[1]
    );
    // The four cylinders (r = 0.15 at (+-0.6, +-0.6)) on the diagonal rays 3, 9, 15, 21.
    let diag = 0.6 * 2f32.sqrt() - 0.15;
    for i in [3, 9, 15, 21] {
        assert!(close(r[i], diag, 1e-5), "ray {i}: {} vs {diag}", r[i]);
    }
    assert_eq!(obs.state[IDX_MIN_RANGE], r[3]);
    assert_eq!(obs.state[IDX_MIN_INDEX], 3.0);

    // Turned left by 90 deg, ray 0 looks at +y and ray 18 at +x.
    let obs = e.set_pose(Pose {
        x: 1.0,
        y: 0.0,
        yaw: core::f32::consts::FRAC_PI_2,
    });
    assert!(close(obs.ranges[18], 0.85, 1e-5), "{}", obs.ranges[18]);
    assert!(close(obs.ranges[0], 1.85, 1e-5), "{}", obs.ranges[0]);
    assert!(close(obs.ranges[6], 2.85, 1e-5), "{}", obs.ranges[6]);
    // Cylinder (0.6, 0.6) seen from (1, 0) heading +y: ray 2 (world 120 deg).
    let expect = ray_circle((1.0, 0.0), 120f32.to_radians(), (0.6, 0.6), 0.15).unwrap();
    assert!(
        close(obs.ranges[2], expect, 1e-4),
        "{} vs {expect}",
        obs.ranges[2]
    );
}

#[test]
fn nothing_within_range_reads_range_max() {
    let text = r#"
name = "open"
[robot]
start = { x = 0.0, y = 0.0 }
[[walls]]
center = [3.0, 0.0]
size = [0.1, 1.0]
[goals]
kind = "list"
x = [1.0, -1.0]
y = [1.0, -1.0]
"#;
    let mut e = Env::new(Scenario::from_toml_str(text, "test").unwrap(), quiet());
    let obs = e.reset(0);
    assert!(close(obs.ranges[0], 2.95, 1e-5), "{}", obs.ranges[0]);
    // 15 deg either side passes the 1 m wall at y = 2.95 * tan(15 deg) = 0.79.
    for i in 1..24 {
        assert_eq!(obs.ranges[i], 3.5, "ray {i}");
    }
    assert_eq!(obs.state[12], 3.5);
}

#[test]
fn collision_fires_below_the_threshold_and_not_before() {
    // Drive straight at the +x wall (inner face 1.85) from x = 1.3, 0.03 m a step (the cylinders
    // at (0.6, +-0.6) are 0.77 m away and get farther).
    let mut e = env("static", quiet());
    e.set_pose(Pose {
        x: 1.3,
        y: 0.0,
        yaw: 0.0,
    });
    e.set_goal((-1.2, -1.2));
    let mut first_collision = None;
    for k in 1..=30u32 {
        let s = e.step(2);
        let d_o = s.obs.state[IDX_MIN_RANGE];
        let d = 0.55 - 0.03 * k as f32;
        assert!(close(d_o, d, 1e-4), "step {k}: d_o {d_o} vs {d}");
        assert_eq!(s.info.collision, d_o < 0.15, "step {k}");
        assert_eq!(s.terminated, s.info.collision);
        // Obstacle term from d_o < 0.5 on.
        let expect_ob = if d_o < 0.5 && !s.info.collision {
            -5.0
        } else {
            0.0
        };
        assert_eq!(s.info.terms.obstacle, expect_ob, "step {k}");
        if s.terminated {
            assert_eq!(s.reward, -1000.0);
            assert_eq!(s.info.terms.terminal, -1000.0);
            first_collision = Some(k);
            break;
        }
    }
    // 0.55 - 0.03 * 13 = 0.16, - 0.03 * 14 = 0.13.
    assert_eq!(first_collision, Some(14));

    // Right at the threshold: 0.151 after the step is safe, 0.149 is a collision.
    for (d_after, collides) in [(0.151f32, false), (0.149, true)] {
        e.set_pose(Pose {
            x: 1.85 - d_after - 0.03,
            y: 0.0,
            yaw: 0.0,
        });
        let s = e.step(2);
        assert!(close(s.obs.state[IDX_MIN_RANGE], d_after, 1e-5));
        assert_eq!(s.info.collision, collides, "d_o {d_after}");
    }
}

#[test]
fn orbiting_obstacles_are_where_the_angular_speed_puts_them() {
    let mut e = env("dynamic", quiet());
    e.reset(5);
    let starts: Vec<[f32; 2]> = e.scenario().obstacles.iter().map(|o| o.center).collect();
    for n in 1..=40u32 {
        let s = e.step(STOP);
        let t = 0.2 * n as f64;
        assert!(close(s.obs.time, t as f32, 1e-5));
        for (i, st) in starts.iter().enumerate() {
            let a = 0.35 * t;
            let expect = [
                (st[0] as f64 * a.cos() - st[1] as f64 * a.sin()) as f32,
                (st[0] as f64 * a.sin() + st[1] as f64 * a.cos()) as f32,
            ];
            let p = e.world().obstacle_position(i);
            assert!(
                close(p[0], expect[0], 1e-5) && close(p[1], expect[1], 1e-5),
                "t {t} obstacle {i}: {p:?} vs {expect:?}"
            );
            // The rapier collider moved too.
            let c = e.world().colliders()[e.world().obstacle_handles()[i]].translation();
            assert_eq!([c.x, c.y], p);
        }
        // And the LIDAR sees the moved cylinder: ray 6 (+y) vs obstacle 0 (start (0.6, 0.6)).
        if n == 10 {
            let p = e.world().obstacle_position(0);
            let expect =
                ray_circle((0.0, 0.0), core::f32::consts::FRAC_PI_2, (p[0], p[1]), 0.15).unwrap();
            assert!(
                close(s.obs.ranges[6], expect, 1e-4),
                "{} vs {expect}",
                s.obs.ranges[6]
            );
        }
    }
    // Stopped robot: the pose never changed.
    assert_eq!(e.observation().pose, Pose::default());
}

#[test]
fn reward_terms_follow_the_closed_form_for_every_action() {
    let mut e = env("static", quiet());
    for action in 0..5 {
        for yaw in [-2.5f32, -1.0, 0.0, 0.4, 1.7, 3.0] {
            e.reset(1);
            e.set_pose(Pose {
                x: -1.0,
                y: 0.0,
                yaw,
            });
            e.set_goal((1.2, 1.2));
            let d_start = e.d_start();
            let s = e.step(action);
            assert!(!s.terminated && !s.info.goal_reached);
            let theta = s.obs.state[IDX_GOAL_BEARING];
            let d = s.obs.state[IDX_GOAL_DISTANCE];
            let t = s.info.terms;
            assert_eq!(t.yaw, yaw_reward(theta, action));
            assert_eq!(t.distance, distance_rate(d, d_start));
            assert!(close(t.distance, 2f32.powf(d / d_start), 1e-5));
            assert_eq!(t.terminal, 0.0);
            assert_eq!(s.reward, 5.0 * t.yaw * t.distance + t.obstacle + t.terminal);
        }
    }
    // Goal dead ahead after the step (driving straight keeps theta_g = 0): values [.5,.75,1,.75,.5]
    // * 5 * r_d.
    let rates = [0.5f32, 0.75, 1.0, 0.75, 0.5];
    for (i, rate) in rates.iter().enumerate() {
        assert!(close(yaw_reward(0.0, i) * 5.0, rate * 5.0, 1e-6));
    }
    e.set_pose(Pose {
        x: -1.2,
        y: 0.0,
        yaw: 0.0,
    });
    e.set_goal((1.2, 0.0));
    let d_start = e.d_start();
    let s = e.step(2);
    assert_eq!(s.obs.state[IDX_GOAL_BEARING], 0.0);
    let r_d = 2f32.powf((d_start - 0.03) / d_start);
    assert!(
        close(s.reward, 5.0 * 1.0 * r_d, 1e-4),
        "{} vs {}",
        s.reward,
        5.0 * r_d
    );
}

#[test]
fn reaching_a_goal_respawns_it_resets_d_start_and_the_episode_goes_on() {
    let mut e = env("static", quiet());
    e.reset(3);
    e.set_pose(Pose {
        x: 1.0,
        y: -1.2,
        yaw: 0.0,
    });
    e.set_goal((1.25, -1.2));
    let s = e.step(2); // 0.25 -> 0.22: not yet
    assert!(!s.info.goal_reached);
    let s = e.step(2); // 0.19 < 0.2: reached
    assert!(s.info.goal_reached && !s.terminated && !s.truncated);
    assert_eq!(s.reward, 500.0);
    assert_eq!(s.info.terms.terminal, 500.0);
    assert_eq!(s.info.goals, 1);
    assert!(s.info.distance < 0.2);
    let new_goal = s.obs.goal;
    assert_ne!(new_goal, (1.25, -1.2));
    let sc = e.scenario();
    assert!(grid_accepts(
        &sc.goals,
        &sc.obstacles,
        [1.25, -1.2],
        [new_goal.0, new_goal.1]
    ));
    let p = s.obs.pose;
    let d = (new_goal.0 - p.x).hypot(new_goal.1 - p.y);
    assert_eq!(e.d_start(), d);
    assert!(
        close(s.obs.state[IDX_GOAL_DISTANCE], d, 1e-6),
        "the state shows the new goal"
    );
    // The episode continues with the new goal and d_start: r_d starts near 2 again.
    let s = e.step(STOP);
    assert!(!s.terminated && s.info.goals == 1);
    assert!(close(s.info.terms.distance, 2.0, 1e-5));
}

#[test]
fn list_goals_in_complex_never_repeat_twice_running() {
    let mut e = env("complex", quiet());
    let sc = e.scenario().clone();
    let sim_host::GoalRule::List { x, y, .. } = &sc.goals else {
        panic!("complex uses a list")
    };
    let mut prev = e.observation().goal;
    assert_eq!(prev, (0.6, 0.0));
    for k in 0..300 {
        // Teleport onto the goal, step with a stop: reached, respawned.
        e.set_pose(Pose {
            x: prev.0,
            y: prev.1,
            yaw: 0.0,
        });
        e.set_goal(prev);
        let s = e.step(STOP);
        if s.terminated {
            e.reset(k);
            prev = e.observation().goal;
            continue;
        }
        assert!(s.info.goal_reached, "k {k}");
        let g = s.obs.goal;
        assert_ne!(g, prev, "same goal twice running");
        assert!(
            x.iter().zip(y).any(|(&gx, &gy)| (gx, gy) == g),
            "{g:?} from the list"
        );
        prev = g;
    }
}

#[test]
fn five_hundred_steps_truncate_and_a_collision_terminates() {
    let mut e = env("static", quiet());
    e.reset(0);
    for k in 1..=500u32 {
        let s = e.step(STOP);
        assert!(!s.terminated);
        assert_eq!(s.truncated, k == 500, "step {k}");
        assert_eq!(s.info.step, k);
    }
    let mut p = quiet();
    p.max_steps = 7;
    let mut e = Env::new(Scenario::builtin("static").unwrap(), p);
    let flags: Vec<bool> = (0..7).map(|_| e.step(STOP).truncated).collect();
    assert_eq!(flags, [false, false, false, false, false, false, true]);
    // Collision: aim at the cylinder at (0.6, 0.6), 0.70 m away: about 19 steps.
    let mut e = env("static", quiet());
    e.set_pose(Pose {
        x: 0.0,
        y: 0.0,
        yaw: core::f32::consts::FRAC_PI_4,
    });
    let mut terminated = false;
    for _ in 0..30 {
        let s = e.step(2);
        if s.terminated {
            assert!(s.info.collision && !s.truncated);
            terminated = true;
            break;
        }
    }
    assert!(terminated, "drove into the cylinder at (0.6, 0.6)");
}

fn trace(env: &mut Env, seed: u64, actions: &[usize]) -> Vec<(Vec<u32>, u32, bool, bool)> {
    env.reset(seed);
    let mut ep = 0;
    actions
        .iter()
        .map(|&a| {
            let s: Step = env.step(a);
            if s.terminated || s.truncated {
                ep += 1;
                env.reset(seed * 1000 + ep);
            }
            (
                s.obs.state.iter().map(|v| v.to_bits()).collect(),
                s.reward.to_bits(),
                s.terminated,
                s.truncated,
            )
        })
        .collect()
}

#[test]
fn same_seed_same_trace_different_seed_different_trace() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let actions: Vec<usize> = (0..1500).map(|_| rng.random_range(0..5)).collect();
    for (name, _) in BUILTIN {
        let mut a = env(name, EnvParams::default());
        let mut b = env(name, EnvParams::default());
        let ta = trace(&mut a, 42, &actions);
        assert_eq!(ta, trace(&mut b, 42, &actions), "{name}: two envs");
        assert_eq!(
            ta,
            trace(&mut a, 42, &actions),
            "{name}: the same env reset again"
        );
        assert_ne!(ta, trace(&mut b, 43, &actions), "{name}: another seed");
    }
    // In (c) the seed also moves the cylinders.
    let mut a = env("complex", quiet());
    a.reset(1);
    let mut b = env("complex", quiet());
    b.reset(2);
    for _ in 0..5 {
        a.step(STOP);
        b.step(STOP);
    }
    assert_ne!(
        a.world().obstacle_position(0),
        b.world().obstacle_position(0)
    );
}

#[test]
fn vec_env_matches_single_envs_for_any_thread_count() {
    let sc = Scenario::builtin("complex").unwrap();
    let seeds: Vec<u64> = (100..105).collect();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let actions: Vec<Vec<usize>> = (0..200)
        .map(|_| (0..5).map(|_| rng.random_range(0..5)).collect())
        .collect();
    let run = |threads: usize| {
        let mut v = VecEnv::new(sc.clone(), EnvParams::default(), 5, threads);
        v.reset(&seeds);
        let mut out = Vec::new();
        for a in &actions {
            for (i, s) in v.step(a).into_iter().enumerate() {
                if s.terminated || s.truncated {
                    v.reset_one(i, 7 + i as u64);
                }
                out.push((s.obs.state.map(f32::to_bits), s.reward.to_bits()));
            }
        }
        out
    };
    let one = run(1);
    assert_eq!(one, run(2));
    assert_eq!(one, run(3));
    // Env 0 alone gives the same steps as VecEnv's env 0.
    let mut e = Env::new(sc.clone(), EnvParams::default());
    e.reset(seeds[0]);
    for (k, a) in actions.iter().enumerate() {
        let s = e.step(a[0]);
        assert_eq!(
            (s.obs.state.map(f32::to_bits), s.reward.to_bits()),
            one[k * 5]
        );
        if s.terminated || s.truncated {
            e.reset(7);
        }
    }
}

#[test]
fn the_robot_never_overlaps_a_shape_without_a_collision() {
    // At every scan, a disc that overlaps a wall or cylinder must have been seen (d_o < 0.15);
    // the overlaps are counted, so that the check is known to have run.
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let mut overlaps = 0;
    for (name, _) in BUILTIN {
        let mut e = env(name, quiet());
        let mut seed = 0;
        e.reset(seed);
        for _ in 0..6000 {
            let s = e.step(rng.random_range(0..5));
            let clearance = e.world().robot_clearance(s.obs.pose);
            if clearance <= 0.0 {
                overlaps += 1;
                assert!(
                    s.info.collision,
                    "{name}: overlap {clearance} at {:?} without a collision",
                    s.obs.pose
                );
            }
            if s.terminated || s.truncated {
                seed += 1;
                e.reset(seed);
            }
        }
    }
    eprintln!("{overlaps} overlapping steps checked");
    assert!(
        overlaps > 0,
        "no step overlapped a shape: the check never ran"
    );
}

#[test]
fn wheel_commands_are_saturated_and_match_actions() {
    let limits = RobotLimits::BURGER;
    let p = quiet();
    let mut a = env("static", p.clone());
    let mut b = env("static", p.clone());
    for i in 0..5 {
        let sa = a.step(i);
        let sb = b.step_command(limits.command(&p.actions, i));
        assert_eq!(sa.obs.state, sb.obs.state);
        assert_eq!(
            sa.reward, sb.reward,
            "action {i}: the yaw term uses the matching action"
        );
    }
    // A wild command is saturated: at most max_wheel_speed * r * 0.2 s of travel.
    a.reset(0);
    let s = a.step_command(WheelCommand {
        left: 100.0,
        right: 100.0,
    });
    let travelled = s.obs.pose.x.hypot(s.obs.pose.y);
    assert!(
        close(
            travelled,
            limits.max_wheel_speed * limits.wheel_radius * 0.2,
            1e-5
        ),
        "{travelled}"
    );
    let before = a.observation().pose;
    let s = a.step_command(WheelCommand {
        left: f32::NAN,
        right: 1.0,
    });
    assert_eq!(s.obs.pose, before, "a non-finite command is a stop");
    assert!(s.obs.state.iter().all(|v| v.is_finite()));
    // Out-of-range actions stop.
    let before = a.observation().pose;
    assert_eq!(a.step(5).obs.pose, before);
    assert_eq!(a.step(usize::MAX).obs.pose, before);
}

#[test]
fn unicycle_arc_is_exact() {
    let p0 = Pose {
        x: 0.3,
        y: -0.2,
        yaw: 0.7,
    };
    for (v, w) in [(0.15f32, 1.5f32), (0.15, -0.75), (0.15, 0.0), (0.0, 1.5)] {
        let exact = integrate_unicycle(p0, v, w, 0.2);
        // Fine Euler substeps converge to it.
        let (mut x, mut y, mut yaw) = (p0.x as f64, p0.y as f64, p0.yaw as f64);
        let n = 200_000;
        let h = 0.2 / n as f64;
        for _ in 0..n {
            x += v as f64 * yaw.cos() * h;
            y += v as f64 * yaw.sin() * h;
            yaw += w as f64 * h;
        }
        assert!(
            close(exact.x, x as f32, 1e-6) && close(exact.y, y as f32, 1e-6),
            "{v} {w}"
        );
        assert!(close(
            exact.yaw,
            policy_core::state::wrap_angle(yaw as f32),
            1e-6
        ));
    }
    // A full circle comes back.
    let full = integrate_unicycle(p0, 0.15, 1.5, core::f32::consts::TAU / 1.5);
    assert!(close(full.x, p0.x, 1e-6) && close(full.y, p0.y, 1e-6));
}

#[test]
fn random_walkers_bounce_and_stay_out_of_the_walls() {
    let mut e = env("complex", quiet());
    e.reset(21);
    let starts = [
        e.world().obstacle_position(0),
        e.world().obstacle_position(1),
    ];
    let mut far = [0.0f32; 2];
    let mut directions = [Vec::new(), Vec::new()];
    let mut prev = starts;
    // 4000 steps = 800 s: with 0.1 m/s, 80 m of travel each, many bounces.
    for _ in 0..4000 {
        e.step(STOP); // stepping on after a terminal step is allowed and keeps simulating
        for i in 0..2 {
            let p = e.world().obstacle_position(i);
            let c = e.world().obstacle_clearance(i);
            assert!(c > -0.01, "obstacle {i} at {p:?} is {c} m into a shape");
            assert!(
                p[0].abs() < 2.35 && p[1].abs() < 2.35,
                "obstacle {i} left the room: {p:?}"
            );
            far[i] = far[i].max((p[0] - starts[i][0]).hypot(p[1] - starts[i][1]));
            let (dx, dy) = (p[0] - prev[i][0], p[1] - prev[i][1]);
            let step_len = dx.hypot(dy);
            assert!(
                step_len <= 0.1 * 0.2 + 0.011,
                "obstacle {i} jumped {step_len} m"
            );
            if step_len > 1e-4 {
                directions[i].push(dy.atan2(dx));
            }
            prev[i] = p;
        }
    }
    for i in 0..2 {
        assert!(
            far[i] > 2.0,
            "obstacle {i} wandered only {} m from its start",
            far[i]
        );
        let distinct = directions[i]
            .windows(2)
            .filter(|w| (w[0] - w[1]).abs() > 1e-3)
            .count();
        assert!(
            distinct > 50,
            "obstacle {i} changed heading only {distinct} times"
        );
    }
}
