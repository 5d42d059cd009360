//! The real robot's sensor and drive options (docs/SPEC.md section 22): the beam caster against
//! its brute force, each knob changing what it should and nothing else, and the paper's robot
//! unchanged with every option off.

use policy_core::state::{IDX_GOAL_DISTANCE, IDX_MIN_RANGE, N_RAYS, Pose, goal_polar};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sim_host::scenario::BUILTIN;
use sim_host::sensor::{DriveModel, InvalidReturn, ScanModel, beam_directions};
use sim_host::world::World;
use sim_host::{Env, EnvParams, Scenario};

#[path = "support/paper_digest.rs"]
mod paper_digest;

/// The paper's robot: exact 24 rays without noise.
fn quiet() -> EnvParams {
    EnvParams {
        scan: sim_host::ScanModel {
            noise_sd: 0.0,
            ..sim_host::ScanModel::PAPER
        },
        ..EnvParams::default()
    }
}

/// A noise-free, fault-free scan of `beams` beams.
fn clean_beams(beams: u32) -> ScanModel {
    ScanModel {
        beams,
        noise_sd: 0.0,
        ..ScanModel::PAPER
    }
}

fn with_scan(scan: ScanModel) -> EnvParams {
    EnvParams { scan, ..quiet() }
}

fn origin() -> Pose {
    Pose {
        x: 0.0,
        y: 0.0,
        yaw: 0.0,
    }
}

#[test]
fn beam_caster_equals_its_brute_force_bit_for_bit() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for (name, _) in BUILTIN {
        let scenario = Scenario::builtin(name).unwrap();
        let mut world = World::new(&scenario, 0.105);
        world.reset(&mut rng);
        let (x0, y0, x1, y1) = scenario.bounds();
        for (beams, offset) in [
            (24, 0.0),
            (25, 0.3),
            (97, -1.1),
            (360, 0.0),
            (460, 2.0),
            (1440, 0.01),
        ] {
            let dirs = beam_directions(&ScanModel {
                beams,
                angle_offset: offset,
                ..ScanModel::PAPER
            });
            let n = dirs.len();
            for step in 0..40 {
                world.advance(0.2 * step as f64, 0.2, &mut rng);
                let pose = Pose {
                    x: rng.random_range(x0..x1),
                    y: rng.random_range(y0..y1),
                    yaw: rng.random_range(-7.0..7.0),
                };
                for range_max in [3.5, 8.0] {
                    let (mut a, mut ha) = (vec![0.0; n], vec![false; n]);
                    let (mut b, mut hb) = (vec![0.0; n], vec![false; n]);
                    world.cast_beams(pose, &dirs, range_max, &mut a, &mut ha);
                    world.cast_beams_brute_force(pose, &dirs, range_max, &mut b, &mut hb);
                    let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                    assert_eq!(bits(&a), bits(&b), "{name}, {beams} beams, {pose:?}");
                    assert_eq!(ha, hb);
                }
            }
        }
    }
}

#[test]
fn with_every_option_off_the_papers_trajectories_are_unchanged() {
    // Recorded from the simulator before the options existed (commit c4911ec), with
    // `paper_digest.rs`'s own test printing them.
    let expected = [
        ("static", PAPER_DIGESTS[0]),
        ("dynamic", PAPER_DIGESTS[1]),
        ("complex", PAPER_DIGESTS[2]),
        ("dynamic-robotis", PAPER_DIGESTS[3]),
        ("crowd", PAPER_DIGESTS[4]),
    ];
    for (name, digest) in expected {
        assert_eq!(
            paper_digest::paper_digest(name, 500),
            digest,
            "{name}: the paper robot's trajectory changed"
        );
    }
}

const PAPER_DIGESTS: [u64; 5] = [
    0x0edc31773e027ea2,
    0xbb4c451e6735e833,
    0xea9e67abe12edad9,
    0x3e3be7909804597c,
    0x6a66a82f86219306,
];

#[test]
fn twenty_four_clean_beams_on_the_rays_give_the_papers_state() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for name in ["static", "complex", "crowd"] {
        let scenario = Scenario::builtin(name).unwrap();
        let mut paper = Env::new(scenario.clone(), quiet());
        let mut pooled = Env::new(scenario.clone(), with_scan(clean_beams(24)));
        let (x0, y0, x1, y1) = scenario.bounds();
        for _ in 0..200 {
            let pose = Pose {
                x: rng.random_range(x0..x1),
                y: rng.random_range(y0..y1),
                yaw: rng.random_range(-3.1..3.1),
            };
            let a = paper.set_pose(pose).state;
            let b = pooled.set_pose(pose).state;
            // The beams' directions are computed in f64, the rays' in f32: a few ulps apart.
            for i in 0..N_RAYS {
                assert!(
                    (a[i] - b[i]).abs() < 1e-4,
                    "{name} {pose:?} ray {i}: {} vs {}",
                    a[i],
                    b[i]
                );
            }
            assert_eq!(a[IDX_GOAL_DISTANCE], b[IDX_GOAL_DISTANCE]);
        }
        assert_eq!(pooled.beams().len(), 24);
        assert!(paper.beams().is_empty());
    }
}

#[test]
fn a_cylinder_between_two_rays_shows_only_with_pooled_beams() {
    // Static: cylinders of radius 0.15 at (+-0.6, +-0.6). From (-1.5, -1.5) the one at
    // (-0.6, -0.6) is 1.273 m away at 45 degrees; heading 52.5 degrees puts it between rays 0
    // and 23, each passing its centre at 1.273 * sin(7.5 deg) = 0.166 m > 0.15 m.
    let pose = Pose {
        x: -1.5,
        y: -1.5,
        yaw: 52.5f32.to_radians(),
    };
    let mut paper = Env::new(Scenario::builtin("static").unwrap(), quiet());
    let rays = paper.set_pose(pose).ranges;
    assert!(rays[0] > 2.0 && rays[23] > 2.0, "{} {}", rays[0], rays[23]);
    let mut lds = Env::new(
        Scenario::builtin("static").unwrap(),
        with_scan(clean_beams(360)),
    );
    let pooled = lds.set_pose(pose).ranges;
    let seen = pooled[0].min(pooled[23]);
    let expect = 0.9 * 2f32.sqrt() - 0.15;
    assert!((seen - expect).abs() < 0.01, "pooled {seen} vs {expect}");
}

#[test]
fn invalid_returns_are_encoded_as_asked_and_never_reach_the_state() {
    for (value, is_it) in [
        (InvalidReturn::Zero, (|x: f32| x == 0.0) as fn(f32) -> bool),
        (InvalidReturn::Nan, |x: f32| x.is_nan()),
        (InvalidReturn::Inf, |x: f32| x == f32::INFINITY),
        (InvalidReturn::RangeMax, |x: f32| x == 3.5),
    ] {
        let scan = ScanModel {
            invalid_rate: 0.3,
            invalid_value: value,
            ..clean_beams(360)
        };
        let mut env = Env::new(Scenario::builtin("static").unwrap(), with_scan(scan));
        let mut invalid = 0;
        let mut total = 0;
        for k in 0..50 {
            let obs = env.set_pose(Pose {
                x: 0.1 * (k % 5) as f32,
                y: -0.1,
                yaw: 0.3 * k as f32,
            });
            // Every beam hits a wall in the 3.7 m room (within 3.5 m of the centre region).
            invalid += env.beams().iter().filter(|&&b| is_it(b)).count();
            total += env.beams().len();
            for r in obs.ranges {
                assert!(r.is_finite() && (0.12..=3.5).contains(&r), "{value:?}: {r}");
            }
        }
        let share = invalid as f64 / total as f64;
        assert!((share - 0.3).abs() < 0.02, "{value:?}: share {share}");
    }
    // Every beam invalid: the state reads free all round, yet driving into a wall still collides
    // (the world judges collisions on the true distance, docs/SPEC.md section 22).
    let blind = ScanModel {
        invalid_rate: 1.0,
        invalid_value: InvalidReturn::Nan,
        ..clean_beams(360)
    };
    let mut env = Env::new(Scenario::builtin("static").unwrap(), with_scan(blind));
    env.set_pose(Pose {
        x: 1.5,
        y: 0.0,
        yaw: 0.0,
    });
    let mut collided = false;
    for _ in 0..20 {
        let s = env.step(2);
        assert_eq!(s.obs.state[IDX_MIN_RANGE], 3.5);
        if s.terminated {
            collided = true;
            assert!(s.info.collision);
            break;
        }
    }
    assert!(collided, "a blind robot driving into a wall must collide");
}

#[test]
fn blind_zone_and_far_limit_make_returns_invalid() {
    // Facing the +x wall from 0.1 m short of the 0.16 m blind zone's edge... from x = 1.7 the
    // wall's face (1.85) is 0.15 m ahead: inside the LDS-02's 0.16 m blind zone.
    let scan = ScanModel {
        range_min: 0.16,
        invalid_value: InvalidReturn::Nan,
        ..clean_beams(360)
    };
    let mut env = Env::new(Scenario::builtin("static").unwrap(), with_scan(scan));
    env.set_pose(Pose {
        x: 1.7,
        y: 0.0,
        yaw: 0.0,
    });
    assert!(env.beams()[0].is_nan(), "{}", env.beams()[0]);
    // Beam 180 looks back at the -x wall, 3.55 m away: beyond a 3.5 m far limit, invalid; with
    // the LDS-02's 8 m it reads the distance (the state still clips it at 3.5).
    assert!(env.beams()[180].is_nan());
    let far = ScanModel {
        range_max: 8.0,
        ..scan
    };
    let mut env = Env::new(Scenario::builtin("static").unwrap(), with_scan(far));
    let obs = env.set_pose(Pose {
        x: 1.7,
        y: 0.0,
        yaw: 0.0,
    });
    assert!(
        (env.beams()[180] - 3.55).abs() < 1e-4,
        "{}",
        env.beams()[180]
    );
    assert_eq!(obs.ranges[12], 3.5);
}

#[test]
fn range_noise_grows_with_range_when_proportional() {
    // sd = max(noise_sd, noise_rel * r): 0.01 at 0.15 m, 0.05 * 1.85 = 0.0925 at 1.85 m.
    let scan = ScanModel {
        noise_sd: 0.01,
        noise_rel: 0.05,
        ..clean_beams(360)
    };
    let mut env = Env::new(Scenario::builtin("static").unwrap(), with_scan(scan));
    let sd_of = |env: &mut Env, pose: Pose, truth: f32| {
        let draws: Vec<f64> = (0..4000)
            .map(|_| {
                env.set_pose(pose);
                (env.beams()[0] - truth) as f64
            })
            .collect();
        let mean = draws.iter().sum::<f64>() / draws.len() as f64;
        (draws.iter().map(|d| (d - mean).powi(2)).sum::<f64>() / draws.len() as f64).sqrt()
    };
    let near = sd_of(&mut env, Pose { x: 1.7, ..origin() }, 0.15);
    let far = sd_of(&mut env, origin(), 1.85);
    assert!((near - 0.01).abs() < 0.001, "near sd {near}");
    assert!((far - 0.0925).abs() < 0.006, "far sd {far}");
}

#[test]
fn an_angular_offset_turns_the_beams() {
    // Offsetting beam 0 by one increment makes beam k read what beam k + 1 read before.
    let base = clean_beams(360);
    let turned = ScanModel {
        angle_offset: base.angle_increment(),
        ..base
    };
    let pose = Pose {
        x: 0.3,
        y: -0.2,
        yaw: 0.4,
    };
    let mut a = Env::new(Scenario::builtin("static").unwrap(), with_scan(base));
    let mut b = Env::new(Scenario::builtin("static").unwrap(), with_scan(turned));
    a.set_pose(pose);
    b.set_pose(pose);
    for k in 0..360 {
        let (x, y) = (b.beams()[k], a.beams()[(k + 1) % 360]);
        assert!((x - y).abs() < 1e-3 * y.max(1.0), "beam {k}: {x} vs {y}");
    }
}

#[test]
fn command_latency_applies_each_command_one_period_late() {
    let actions = [4usize, 4, 0, 2, 3, 1, 2, 2];
    let run = |latency: u32| {
        let params = EnvParams {
            drive: DriveModel {
                command_latency: latency,
                ..DriveModel::default()
            },
            ..quiet()
        };
        let mut env = Env::new(Scenario::builtin("static").unwrap(), params);
        env.reset(0);
        actions.map(|a| env.step(a).obs.pose)
    };
    let now = run(0);
    let late = run(1);
    let start = Scenario::builtin("static").unwrap().robot.start;
    // The first period holds the stop the episode starts with.
    assert_eq!(late[0], start);
    // From then on the late robot's motion is the prompt one's, a period behind: the same arcs.
    let delta = |a: Pose, b: Pose| ((b.x - a.x).hypot(b.y - a.y), b.yaw - a.yaw);
    for t in 1..actions.len() {
        let (d_late, _) = delta(late[t - 1], late[t]);
        let (d_now, _) = delta(if t >= 2 { now[t - 2] } else { start }, now[t - 1]);
        assert!(
            (d_late - d_now).abs() < 1e-5,
            "step {t}: {d_late} vs {d_now}"
        );
    }
}

#[test]
fn wheel_noise_and_odometry_drift_move_what_they_should() {
    let drift = EnvParams {
        drive: DriveModel {
            odom_noise_trans: 0.1,
            odom_noise_rot: 0.1,
            ..DriveModel::default()
        },
        ..quiet()
    };
    let mut env = Env::new(Scenario::builtin("static").unwrap(), drift);
    let mut exact = Env::new(Scenario::builtin("static").unwrap(), quiet());
    env.reset(1);
    exact.reset(1);
    for a in [2, 3, 2, 1, 2, 2, 4, 2] {
        let s = env.step(a);
        let e = exact.step(a);
        // Drift leaves the true motion alone and moves only the pose the robot senses.
        assert_eq!(s.obs.pose, e.obs.pose);
        assert_ne!(s.obs.odom, s.obs.pose);
        assert_eq!(e.obs.odom, e.obs.pose);
        // The state is built from the sensed pose, the reward's distance from the true one.
        let (d_odom, _) = goal_polar(s.obs.odom, s.obs.goal);
        assert_eq!(s.obs.state[IDX_GOAL_DISTANCE], d_odom);
        assert_eq!(s.info.distance, goal_polar(s.obs.pose, s.obs.goal).0);
    }
    let slip = EnvParams {
        drive: DriveModel {
            wheel_noise: 0.1,
            ..DriveModel::default()
        },
        ..quiet()
    };
    let mut env = Env::new(Scenario::builtin("static").unwrap(), slip);
    exact.reset(1);
    env.reset(1);
    let s = env.step(2);
    let e = exact.step(2);
    assert_ne!(s.obs.pose, e.obs.pose, "noisy wheels follow another path");
    assert_eq!(
        s.obs.odom, s.obs.pose,
        "odometry without drift is the true pose"
    );
}

#[test]
fn bad_options_are_refused_with_the_field_named() {
    let params = with_scan(ScanModel {
        beams: 10,
        ..ScanModel::PAPER
    });
    assert!(params.validate().unwrap_err().contains("scan.beams"));
    // The paper's rays take noise_sd only: a field they would ignore is refused.
    for scan in [
        ScanModel {
            noise_rel: 0.05,
            ..ScanModel::PAPER
        },
        ScanModel {
            invalid_rate: 0.01,
            ..ScanModel::PAPER
        },
        ScanModel {
            angle_offset: 0.1,
            ..ScanModel::PAPER
        },
        ScanModel {
            range_min: 0.12,
            ..ScanModel::PAPER
        },
        ScanModel {
            invalid_value: InvalidReturn::Nan,
            ..ScanModel::PAPER
        },
    ] {
        let err = with_scan(scan).validate().unwrap_err();
        assert!(err.contains("with beams = 0"), "{err}");
    }
    let json = r#"{"scan": "lds02", "drive": {"command_latency": 1}}"#;
    let p: EnvParams = serde_json::from_str(json).unwrap();
    assert_eq!(p.scan, ScanModel::LDS02);
    assert_eq!(p.drive.command_latency, 1);
    let err = serde_json::from_str::<EnvParams>(r#"{"scan": {"beams": 360, "noise": 1}}"#)
        .unwrap_err()
        .to_string();
    assert!(err.contains("noise"), "{err}");
}

#[test]
fn a_scenario_file_names_its_sensor_and_drive_and_a_callers_choice_wins() {
    let base = sim_host::scenario::BUILTIN
        .iter()
        .find(|(name, _)| *name == "static")
        .unwrap()
        .1;
    let text = format!("scan = \"lds02\"\n{base}\n[drive]\ncommand_latency = 1\n");
    let scenario = Scenario::from_toml_str(&text, "named.toml").unwrap();
    assert_eq!(scenario.scan, Some(ScanModel::LDS02));
    assert_eq!(scenario.drive.unwrap().command_latency, 1);
    // The caller's defaults take the scenario's sensor and drive ...
    let env = Env::new(scenario.clone(), EnvParams::default());
    assert_eq!(env.params().scan, ScanModel::LDS02);
    assert_eq!(env.params().drive.command_latency, 1);
    assert_eq!(env.beams().len(), 460);
    // ... and a caller's own choice wins.
    let own = EnvParams {
        scan: ScanModel::LDS01,
        drive: DriveModel {
            wheel_noise: 0.1,
            ..DriveModel::default()
        },
        ..EnvParams::default()
    };
    let env = Env::new(scenario, own);
    assert_eq!(env.params().scan, ScanModel::LDS01);
    assert_eq!(env.params().drive.command_latency, 0);
    // A table works as well as a preset, and a bad value names the field and the line.
    let table = format!("scan = {{ beams = 360, invalid_rate = 0.1 }}\n{base}");
    let scan = Scenario::from_toml_str(&table, "t.toml")
        .unwrap()
        .scan
        .unwrap();
    assert_eq!((scan.beams, scan.invalid_rate), (360, 0.1));
    let bad = format!("{base}\n[drive]\ncommand_latency = 9\n");
    let e = Scenario::from_toml_str(&bad, "bad.toml")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("bad.toml") && e.contains("command_latency"),
        "{e}"
    );
    let bad = format!("scan = \"lds03\"\n{base}");
    let e = Scenario::from_toml_str(&bad, "bad.toml")
        .unwrap_err()
        .to_string();
    assert!(e.contains("lds03"), "{e}");
    // Without either, nothing changes: the builtins name none.
    for (name, _) in sim_host::scenario::BUILTIN {
        let s = Scenario::builtin(name).unwrap();
        assert_eq!((s.scan, s.drive), (None, None), "{name}");
    }
}
