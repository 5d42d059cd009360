//! The report's prose on how our set-up differs from the paper's: simulator, control period,
//! success, reward, hyperparameters, seeds, evaluation, transfer, and what each scenario's moving
//! obstacles do (from its scenario file), every figure read from the code's own defaults.

use std::fmt::Write as _;

use super::args::CompareArgs;
use super::paper::paper_seconds_per_step;
use super::runs::scenario_stem;
use crate::config::TrainConfig;

/// What each scenario's moving obstacles do, from its scenario file.
fn motion_notes(scenario: &str, robot_speed: f32) -> String {
    let Ok(s) = sim_host::load_scenario(scenario) else {
        return format!("{scenario}: (could not be loaded)");
    };
    let mut parts = Vec::new();
    for o in &s.obstacles {
        let text = match &o.motion {
            sim_host::Motion::Static => continue,
            sim_host::Motion::Orbit {
                center,
                angular_speed,
            } => {
                let r =
                    ((o.center[0] - center[0]).powi(2) + (o.center[1] - center[1]).powi(2)).sqrt();
                let v = angular_speed.abs() * r;
                format!(
                    "cylinder r {:.2} m orbiting ({:.1}, {:.1}) at {angular_speed} rad/s, radius \
                     {r:.2} m: {v:.2} m/s ({:.1}x the robot's {robot_speed} m/s)",
                    o.radius,
                    center[0],
                    center[1],
                    v / robot_speed
                )
            }
            sim_host::Motion::RandomWalk {
                speed,
                turn_interval,
            } => format!(
                "cylinder r {:.2} m on a random walk at {speed} m/s, new heading every {}-{} s \
                 (our choice: the paper and docs/SPEC.md give no speed)",
                o.radius, turn_interval[0], turn_interval[1]
            ),
            sim_host::Motion::Pedestrian { speed, sees_robot } => format!(
                "pedestrian r {:.2} m walking to goals at {speed} m/s by ORCA, {} the robot                  (docs/SPEC.md section 23)",
                o.radius,
                if *sees_robot { "seeing" } else { "blind to" }
            ),
        };
        if !parts.contains(&text) {
            parts.push(text);
        }
    }
    let moving = s
        .obstacles
        .iter()
        .filter(|o| o.motion != sim_host::Motion::Static)
        .count();
    if parts.is_empty() {
        format!("`{}`: no moving obstacle", scenario_stem(scenario))
    } else {
        format!(
            "`{}`: {moving} moving: {}",
            scenario_stem(scenario),
            parts.join("; ")
        )
    }
}

/// The report's "Differences in set-up from the paper" list, one Markdown item per line.
pub fn setup_differences(args: &CompareArgs, scenarios: &[String]) -> String {
    let env = sim_host::EnvParams::default();
    let mut s = String::new();
    base_configuration_item(&mut s, &args.base);
    simulator_items(&mut s, &env);
    success_items(&mut s, args);
    moving_obstacles_item(&mut s, &env, scenarios);
    learning_items(&mut s, &env, &args.base);
    evaluation_items(&mut s, args);
    s
}

/// The fields in which the runs' base configuration `c` differs from the defaults, if any.
fn base_configuration_item(s: &mut String, c: &TrainConfig) {
    let changed = crate::run::changed_fields(&TrainConfig::default(), c);
    if !changed.is_empty() {
        let _ = writeln!(
            s,
            "- **Base configuration.** Every run differs from `TrainConfig`'s defaults (the \
             paper's) in: {}.",
            changed
                .iter()
                .map(|c| format!("`{} = {}` (default {})", c.field, c.to, c.from))
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
}

/// The simulator against Gazebo, and our control period against the one the paper's tables
/// imply.
fn simulator_items(s: &mut String, env: &sim_host::EnvParams) {
    let period = env.control_period;
    let paper_period = paper_seconds_per_step();
    let _ = writeln!(
        s,
        "- **Simulator.** Ours is `sim-host`: a 2D world on Rapier/parry (24-ray LIDAR by ray \
         casts, Gaussian noise sd {} m; the robot moves along exact unicycle arcs with no \
         inertia, slip or motor dynamics; obstacles are moved kinematically). The paper used \
         Gazebo (3D physics) under ROS.",
        env.scan.noise_sd
    );
    let _ = writeln!(
        s,
        "- **Control period.** {period} s of simulated time per step (one action per LDS-01 scan \
         at 5 Hz). The paper's Tables 3-5 imply {paper_period:.2} s per step (mean of its \
         seconds / steps), because its Gazebo ran in wall-clock time with training inline. Our \
         seconds per goal are steps x {period} s: **compare steps, not seconds.**"
    );
}

/// What success and the training's steps per goal count.
fn success_items(s: &mut String, args: &CompareArgs) {
    let c = &args.base;
    let _ = writeln!(
        s,
        "- **Success.** As the paper: the share of the {} training episodes (epsilon-greedy, \
         epsilon {} x {}^episode, floor {}) that end without a collision. An episode ends at a \
         collision (terminal) or after {} steps (time limit, truncated; ROBOTIS); reaching a goal \
         does not end it (the goal respawns, ROBOTIS), so a successful episode may hold any \
         number of goals, none included. The paper's step limit is 500 (Sec. 5.3).",
        args.base.episodes, c.epsilon_start, c.epsilon_decay, c.epsilon_min, args.base.max_steps
    );
    let _ = writeln!(
        s,
        "- **Steps per goal in training.** `metrics.csv` records steps and goals per episode, \
         not per goal, so the training figure is the steps of the episodes that reached a goal \
         over the goals they reached: an upper bound, since it counts each such episode's steps \
         after its last goal. The greedy evaluation counts exactly (steps since the episode \
         start or the previous goal, mean over goals reached)."
    );
}

/// What the moving obstacles of each scenario do ([`motion_notes`]).
fn moving_obstacles_item(s: &mut String, env: &sim_host::EnvParams, scenarios: &[String]) {
    let _ = writeln!(
        s,
        "- **Moving obstacles** (from the scenario files; robot speed {} m/s):",
        env.actions.linear
    );
    for sc in scenarios {
        let _ = writeln!(s, "  - {}", motion_notes(sc, env.actions.linear));
    }
}

/// The reward, and the hyperparameters: the paper's Table 2 and ours beyond it.
fn learning_items(s: &mut String, env: &sim_host::EnvParams, c: &TrainConfig) {
    let _ = writeln!(
        s,
        "- **Reward.** Paper Eq. 11-15: goal {:+}, collision {}, step `{} r_yaw r_d`, {} when an \
         obstacle is nearer than {} m (ROBOTIS stage 4 used +1000 / -500).",
        env.goal_reward,
        env.collision_reward,
        env.yaw_scale,
        env.obstacle_reward,
        env.obstacle_distance
    );
    let _ = writeln!(
        s,
        "- **Hyperparameters.** Table 2: Adam lr {}, gamma {}, batch {}, buffer {}, hard target \
         copy every {} environment steps. Not in the paper, ours: one gradient step per \
         environment step from {} stored transitions, Adam eps {:e}, inputs normalised as the \
         exported model does, PER alpha {} / beta {} -> {} / eps {:e} (Schaul et al.), Munchausen \
         alpha {} / tau {} / l0 {} (Vieillard et al.), loss {:?}.",
        c.lr,
        c.gamma,
        c.batch_size,
        c.buffer_size,
        c.target_update,
        c.learning_starts,
        c.adam_eps,
        c.per_alpha,
        c.per_beta_start,
        c.per_beta_end,
        c.per_eps,
        c.m_alpha,
        c.m_tau,
        c.m_clip,
        c.loss
    );
}

/// The seeds, the greedy evaluation and what a transfer run carries over.
fn evaluation_items(s: &mut String, args: &CompareArgs) {
    let _ = writeln!(
        s,
        "- **Seeds.** {} seed(s) per cell ({}), mean +- sample standard deviation; the paper \
         reports one figure per cell and does not say how many runs it made.",
        args.seeds.len(),
        args.seeds
            .iter()
            .map(u64::to_string)
            .collect::<Vec<_>>()
            .join(", ")
    );
    let _ = writeln!(
        s,
        "- **Greedy evaluation** (not in the paper): each final policy, exported to policy-core's \
         int8 format (activation scales calibrated on {} episodes), run for {} episodes with \
         epsilon 0 through the int8 runtime and through the f32 network, on evaluation seeds \
         apart from the training seeds.",
        args.calibration_episodes, args.eval_episodes
    );
    let _ = writeln!(
        s,
        "- **Transfer** (Fig. 12): the target run starts from the source run's final online \
         network (as online and target network), with an empty replay buffer, a fresh Adam and \
         epsilon from {} again; the paper does not say what it carried over.",
        args.base.epsilon_start
    );
}
