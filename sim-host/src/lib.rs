#![doc = include_str!("../README.md")]
#![deny(missing_docs)]
#![forbid(unsafe_code)]

pub mod baseline;
pub mod bench;
pub mod drawn;
pub mod dwb;
pub mod env;
pub mod goals;
pub mod grid;
#[cfg(feature = "ros2")]
pub mod mcap_log;
#[cfg(feature = "ros2")]
pub mod nav2_tree;
pub mod pedestrians;
pub mod planner;
pub mod render;
pub mod reward;
#[cfg(feature = "bus")]
pub mod robot;
pub mod robot_frames;
pub mod robot_loop;
pub mod robot_report;
pub mod rollout;
#[cfg(feature = "ros2")]
pub mod ros2_period;
#[cfg(feature = "ros2")]
pub mod ros2_robot;
pub mod scenario;
pub mod scenario_file;
pub mod sensor;
pub mod trajectory;
pub mod vec_env;
pub mod world;

pub use env::{Env, EnvParams, Observation, RewardTerms, Step, StepInfo, integrate_unicycle};
pub use scenario::{GoalRule, Motion, Obstacle, Scenario, Wall};
pub use scenario_file::{ScenarioError, load_scenario};
pub use sensor::{DriveModel, InvalidReturn, ScanModel};
pub use vec_env::VecEnv;
