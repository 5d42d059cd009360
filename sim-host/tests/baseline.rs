//! The scripted controllers of `sim-host baseline` (the bound a learner is measured against): the
//! oracle never collides in the static world, every controller runs on every builtin and is
//! deterministic per seed, DWB goes around what it sees, and the table and its JSON report the
//! figures that circling cannot win under `trainer-host eval --json`'s names.

use std::process::Command;

use sim_host::baseline::{BaselineReport, Controller, DWB_MARGIN, Envelope, Futures, run_baseline};
use sim_host::rollout::Event;
use sim_host::{EnvParams, Scenario};

const ORACLE: Controller = Controller::Oracle {
    margin: 0.02,
    position_error: 0.0,
    futures: Futures::Extrapolated,
    spread: 0.0,
};

fn no_observer(_: u32, _: Event<'_>) -> Result<(), ()> {
    Ok(())
}

fn params(max_steps: u32) -> EnvParams {
    EnvParams {
        max_steps,
        ..EnvParams::default()
    }
}

#[test]
fn oracle_never_collides_in_the_static_world_and_reaches_goals() {
    let s = Scenario::builtin("static").unwrap();
    let run = run_baseline(&s, &params(500), ORACLE, 8, 1, no_observer).unwrap();
    assert_eq!(run.stats.collisions, 0, "{:?}", run.episodes);
    assert!(
        run.episodes.iter().all(|e| e.goals >= 4),
        "the oracle completes every static episode: {:?}",
        run.episodes
    );
}

/// Under one period of command latency the oracle plans from where the command already sent will
/// leave the robot: collision-free in static, where planning as if each command acted at once
/// kept 46% of 50 episodes (docs/results/taught/README.md section 7).
#[test]
fn the_oracle_plans_past_its_pending_commands() {
    let s = Scenario::builtin("static").unwrap();
    let late = EnvParams {
        drive: sim_host::DriveModel {
            command_latency: 1,
            ..sim_host::DriveModel::default()
        },
        ..params(500)
    };
    let oracle = Controller::Oracle {
        margin: 0.05,
        position_error: 0.0,
        futures: Futures::Extrapolated,
        spread: 0.0,
    };
    let run = run_baseline(&s, &late, oracle, 8, 1, no_observer).unwrap();
    assert_eq!(run.stats.collisions, 0, "{:?}", run.episodes);
    assert!(
        run.episodes.iter().all(|e| e.goals >= 4),
        "{:?}",
        run.episodes
    );
}

/// Every kind of scripted controller, once each.
const EVERY_CONTROLLER: [Controller; 7] = [
    Controller::Circle,
    Controller::Reactive { margin: 0.15 },
    ORACLE,
    Controller::Oracle {
        margin: 0.02,
        position_error: 0.01,
        futures: Futures::Extrapolated,
        spread: 0.5,
    },
    Controller::Oracle {
        margin: 0.02,
        position_error: 0.0,
        futures: Futures::Simulated,
        spread: 0.0,
    },
    Controller::Dwb {
        envelope: Envelope::Learner,
        margin: DWB_MARGIN,
    },
    Controller::Dwb {
        envelope: Envelope::Burger,
        margin: DWB_MARGIN,
    },
];

#[test]
fn every_controller_runs_on_every_builtin() {
    // Two episodes each, so that a drawn scenario's second world (another map, other movers)
    // is driven too; every step's command is one the environment applied.
    let mut steps = 0;
    for (name, _) in sim_host::scenario::BUILTIN {
        let s = Scenario::builtin(name).unwrap();
        for c in EVERY_CONTROLLER {
            let run = run_baseline(&s, &params(40), c, 2, 1, |_, e| {
                if let Event::Step(step) = e {
                    assert!(step.info.pose.x.is_finite() && step.info.pose.y.is_finite());
                    steps += 1;
                }
                Ok::<(), ()>(())
            })
            .unwrap();
            assert_eq!(run.episodes.len(), 2, "{name}: {}", c.label());
            assert!(
                run.episodes.iter().all(|e| e.steps > 0),
                "{name}: {}",
                c.label()
            );
        }
    }
    assert!(steps >= sim_host::scenario::BUILTIN.len() * EVERY_CONTROLLER.len() * 2);
}

/// The oracle's spread widens its berth only around movers that neither follow a known path nor
/// give way: the same drive where there are none (no movers, orbiters, pedestrians who see the
/// robot), another among crowd's random walkers.
#[test]
fn the_oracles_spread_covers_only_random_walkers_and_blind_pedestrians() {
    let poses = |name: &str, spread: f32| {
        let s = Scenario::builtin(name).unwrap();
        let c = Controller::Oracle {
            margin: 0.02,
            position_error: 0.0,
            futures: Futures::Extrapolated,
            spread,
        };
        let mut poses = Vec::new();
        run_baseline(&s, &params(60), c, 2, 1, |_, e| {
            if let Event::Step(step) = e {
                poses.push((step.info.pose.x, step.info.pose.y));
            }
            Ok::<(), ()>(())
        })
        .unwrap();
        poses
    };
    for name in ["static", "dynamic-robotis", "people"] {
        assert_eq!(poses(name, 0.0), poses(name, 1.0), "{name}");
    }
    for name in ["crowd", "people-invisible"] {
        assert_ne!(poses(name, 0.0), poses(name, 1.0), "{name}");
    }
}

/// `clear_actions` is the reactive controller's own test: wherever some move is clear, the
/// reactive controller takes one of them; a wider margin never clears more moves; in a crowd some
/// states have moves it does not clear and some have none clear. Kept from the walkers' returns
/// alone, it clears at least the moves it clears kept from every return, and some states show a
/// walker.
#[test]
fn the_clear_moves_are_the_reactive_controllers() {
    use sim_host::baseline::{ALL_RAYS, clear_actions, rays_on_unforeseeable, reactive_action};
    use sim_host::rollout::{Command, eval_episode_seed, run_episode_seeing_world};
    let s = Scenario::builtin("crowd").unwrap();
    let mut env = sim_host::Env::new(s, params(200));
    let (mut some_unclear, mut none_clear, mut walkers_seen) = (0, 0, 0);
    for e in 0..3 {
        run_episode_seeing_world(
            &mut env,
            e,
            eval_episode_seed(1, e),
            |env, obs| {
                let p = env.params();
                let (narrow, wide) = (
                    clear_actions(p, obs, 0.05, ALL_RAYS),
                    clear_actions(p, obs, 0.25, ALL_RAYS),
                );
                let walkers = rays_on_unforeseeable(env, obs);
                let from_walkers = clear_actions(p, obs, 0.25, walkers);
                assert_eq!(wide & !from_walkers, 0, "{wide:05b} {from_walkers:05b}");
                walkers_seen += usize::from(walkers != 0);
                assert_eq!(wide & !narrow, 0, "{narrow:05b} {wide:05b}");
                let a = reactive_action(p, obs, 0.25);
                assert!(wide == 0 || wide & (1 << a) != 0, "{wide:05b} {a}");
                some_unclear += usize::from(wide != 0b11111);
                none_clear += usize::from(wide == 0);
                Ok::<_, ()>(Command::Action(a))
            },
            |_| Ok(()),
        )
        .unwrap();
    }
    assert!(
        some_unclear > 0 && none_clear > 0 && walkers_seen > 0,
        "{some_unclear} {none_clear} {walkers_seen}"
    );
    // Orbiters and pedestrians who see the robot are not unforeseeable: no ray is theirs.
    for name in ["dynamic-robotis", "people"] {
        let mut env = sim_host::Env::new(Scenario::builtin(name).unwrap(), params(100));
        run_episode_seeing_world(
            &mut env,
            0,
            eval_episode_seed(1, 0),
            |env, obs| {
                assert_eq!(rays_on_unforeseeable(env, obs), 0, "{name}");
                Ok::<_, ()>(Command::Action(reactive_action(env.params(), obs, 0.15)))
            },
            |_| Ok(()),
        )
        .unwrap();
    }
}

#[test]
fn dwb_reaches_goals_in_the_static_world_in_both_envelopes() {
    let s = Scenario::builtin("static").unwrap();
    for envelope in [Envelope::Learner, Envelope::Burger] {
        let c = Controller::Dwb {
            envelope,
            margin: DWB_MARGIN,
        };
        let run = run_baseline(&s, &params(500), c, 4, 1, no_observer).unwrap();
        assert_eq!(run.stats.collisions, 0, "{}: {:?}", c.label(), run.episodes);
        assert!(
            run.episodes.iter().all(|e| e.goals >= 4),
            "{}: {:?}",
            c.label(),
            run.episodes
        );
    }
}

/// The oracle's set of right answers (`Scripted::good_actions`) always holds the action it
/// takes, and sometimes more than one (where first moves tie, one label would be noise).
#[test]
fn the_oracles_right_answers_hold_its_action() {
    use sim_host::baseline::Scripted;
    use sim_host::rollout::{Command, eval_episode_seed, run_episode_seeing_world};
    let s = Scenario::builtin("complex").unwrap();
    let mut env = sim_host::Env::new(s, params(120));
    let mut oracle = Scripted::new(ORACLE, env.params());
    let (mut periods, mut several) = (0, 0);
    for e in 0..2 {
        let seed = eval_episode_seed(1, e);
        let mut started = false;
        run_episode_seeing_world(
            &mut env,
            e,
            seed,
            |env, obs| {
                if !started {
                    oracle.start(env, seed);
                    started = true;
                }
                let command = oracle.command(env, obs);
                let Command::Action(a) = command else {
                    panic!("the oracle answers with actions")
                };
                let good = oracle.good_actions().unwrap();
                assert!(good & (1 << a) != 0, "action {a} not in {good:05b}");
                periods += 1;
                several += usize::from(good.count_ones() > 1);
                Ok::<_, ()>(command)
            },
            |_| Ok(()),
        )
        .unwrap();
    }
    assert!(
        periods > 100 && several > 0,
        "{periods} periods, {several} with ties"
    );
    assert_eq!(
        Scripted::new(Controller::Circle, env.params()).good_actions(),
        None
    );
}

#[test]
fn every_controller_is_deterministic_per_seed() {
    for name in ["dynamic", "crowd"] {
        let s = Scenario::builtin(name).unwrap();
        for c in EVERY_CONTROLLER {
            // Every pose of every step, twice, then with another seed.
            let poses = |seed| {
                let mut out = Vec::new();
                let run = run_baseline(&s, &params(150), c, 2, seed, |_, e| {
                    if let Event::Step(step) = e {
                        out.push(step.info.pose);
                    }
                    Ok::<(), ()>(())
                })
                .unwrap();
                (run.episodes, out)
            };
            let a = poses(5);
            assert_eq!(a, poses(5), "{name}: {}", c.label());
            if c != Controller::Circle {
                assert_ne!(a.1, poses(6).1, "{name}: {} sees the seed", c.label());
            }
        }
    }
}

#[test]
fn position_error_changes_the_oracle_not_the_world() {
    // The oracle's noise comes from its own generator: circling (which ignores it) sees the same
    // world either way, and the noisy oracle's first observation equals the exact one's.
    let s = Scenario::builtin("dynamic").unwrap();
    let first_obs = |c| {
        let mut first = None;
        run_baseline(&s, &params(20), c, 1, 3, |_, e| {
            if let Event::Reset(obs) = e {
                first.get_or_insert(obs.state);
            }
            Ok::<(), ()>(())
        })
        .unwrap();
        first.unwrap()
    };
    let noisy = Controller::Oracle {
        margin: 0.02,
        position_error: 0.03,
        futures: Futures::Extrapolated,
        spread: 0.0,
    };
    assert_eq!(first_obs(ORACLE), first_obs(noisy));
}

#[test]
fn the_table_flags_circling_and_counts_completed_episodes() {
    let out = Command::new(env!("CARGO_BIN_EXE_sim-host"))
        .args([
            "baseline",
            "--scenarios",
            "static",
            "--controllers",
            "circle,oracle",
            "--episodes",
            "2",
            "--max-steps",
            "300",
        ])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let circle = text.lines().find(|l| l.contains("| circle |")).unwrap();
    // Collision-free in every episode, no episode completed: flagged.
    assert!(
        circle.contains("| 100.0 | 0.00 | 0.0 (N = 4) | 100.0 | stalls |"),
        "{circle}"
    );
    let oracle = text.lines().find(|l| l.contains("| oracle")).unwrap();
    assert!(!oracle.contains("stalls"), "{oracle}");
}

#[test]
fn the_json_rows_hold_the_tables_figures_under_evals_names() {
    let dir = std::env::temp_dir().join(format!("baseline-json-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let json = dir.join("rows.json");
    let out = Command::new(env!("CARGO_BIN_EXE_sim-host"))
        .args([
            "baseline",
            "--scenarios",
            "static,general",
            "--controllers",
            "circle,dwb",
        ])
        .args([
            "--episodes",
            "2",
            "--max-steps",
            "200",
            "--scan",
            "lds02",
            "--drive",
            "{ command_latency = 1 }",
            "--json",
        ])
        .arg(&json)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = std::fs::read_to_string(&json).unwrap();
    let rows: Vec<BaselineReport> = serde_json::from_str(&text).unwrap();
    assert_eq!(rows.len(), 4);
    let names: Vec<&str> = rows.iter().map(|r| r.scenario.as_str()).collect();
    assert_eq!(names, ["static", "static", "general", "general"]);
    assert_eq!(rows[0].controller, Controller::Circle);
    assert_eq!(rows[0].figures.goals_per_episode, 0.0);
    assert_eq!(
        (
            rows[0].figures.success_rate,
            rows[0].figures.completion.stall_rate
        ),
        (1.0, 1.0)
    );
    assert_eq!(
        rows[1].scan,
        sim_host::ScanModel::LDS02,
        "the sensor asked for"
    );
    assert_eq!(rows[1].drive.command_latency, 1, "the drive asked for");
    // eval --json's names, at the top level (flattened), as shares.
    let raw: serde_json::Value = serde_json::from_str(&text).unwrap();
    for key in [
        "episodes",
        "success_rate",
        "goals_per_episode",
        "steps_per_goal",
        "seconds_per_goal",
        "completion_rate",
        "stall_rate",
        "mostly_stalls",
        "seed",
    ] {
        assert!(raw[1].get(key).is_some(), "{key} in {}", raw[1]);
    }
    // The Markdown row of DWB in static shows the same goals per episode.
    let table = String::from_utf8_lossy(&out.stdout);
    let row = table
        .lines()
        .find(|l| l.starts_with("| static | dwb"))
        .unwrap();
    assert!(
        row.contains(&format!("| {:.2} |", rows[1].figures.goals_per_episode)),
        "{row}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bad_values_are_refused_with_one_line() {
    let out = Command::new(env!("CARGO_BIN_EXE_sim-host"))
        .args(["baseline", "--margins=-0.01"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("must be >= 0 (m), got -0.01"), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
}

/// What `Futures::Simulated` rests on: a copy of the environment stepped with the robot stopped
/// puts the random walkers where the original puts them whatever the robot does (until a goal
/// is reached), and stepping the copy leaves the original alone.
#[test]
fn a_stopped_copy_predicts_the_walkers_exactly() {
    let mut env = sim_host::Env::new(Scenario::builtin("crowd").unwrap(), params(500));
    env.reset(7);
    let mut copy = env.clone();
    let walkers = Scenario::builtin("crowd").unwrap().obstacles.len();
    for step in 0..40 {
        copy.step(usize::MAX);
        let s = env.step(step % 5);
        assert_eq!(
            s.info.goals, 0,
            "a goal shifts the generator: pick another seed"
        );
        for i in 0..walkers {
            assert_eq!(
                copy.world().obstacle_position(i),
                env.world().obstacle_position(i),
                "walker {i} at step {step}"
            );
        }
    }
}
