//! The node's event loop: DDS samples and a period timer into [`PolicyNode`], its decisions out
//! as `/cmd_vel` and `/turtlenav/status`.
//!
//! One thread, one `smol` executor: each turn races the next scan, odometry, goal, the period
//! timer and Ctrl-C. Before a scan is decided, every odometry and goal sample already received is
//! taken, so a scan sent after its odometry and goal is decided with them (RustDDS hands every
//! reader its samples from one receive thread, in the order they arrived). A sample that does not
//! deserialise is counted and dropped; nothing a peer sends ends the loop. Nav2's `FollowPath`
//! action ([`crate::action_server`]) is polled every [`ACTION_POLL`] and after every event.

use std::path::PathBuf;
use std::time::{Duration, Instant, SystemTime};

use ros2_client::{Node, Publisher, Subscription};
use smol::Timer;
use smol::future::FutureExt;

use crate::action_server::{EndReport, FollowPathServer};
use crate::dds::{self, DdsError};
use crate::follow_path::FollowSettings;
use crate::msgs::{Header, LaserScan, Odometry, PoseStamped, StringMsg, Time, Twist, TwistStamped};
use crate::nav2::{Distro, Humble, Jazzy, Layout};
use crate::policy_node::{Decision, NodeSettings, PolicyNode};
use crate::tf::TfMessage;

/// How often the action server's requests are read: Nav2's behaviour tree waits 20 ms
/// (`default_server_timeout`) for a goal to be answered.
pub const ACTION_POLL: Duration = Duration::from_millis(5);

/// A number > 0 (clap's parser of the path-following options).
fn positive(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        _ => Err(format!("{text:?} is not a number > 0")),
    }
}

/// `turtlenav-ros2`'s options.
#[derive(Clone, Debug, clap::Parser)]
#[command(
    name = "turtlenav-ros2",
    version,
    about = "The int8 obstacle-avoidance policy as a ROS 2 node for a TurtleBot3 (docs/ROS2.md)"
)]
pub struct NodeArgs {
    /// The exported model (policy-core format, e.g. models/turtlenav-general.postcard).
    #[arg(long)]
    pub model: PathBuf,
    /// ROS domain id. Default: `ROS_DOMAIN_ID` from the environment, 0 when unset.
    #[arg(long)]
    pub domain_id: Option<u16>,
    /// The LIDAR's topic.
    #[arg(long, default_value = "/scan")]
    pub scan_topic: String,
    /// The odometry's topic.
    #[arg(long, default_value = "/odom")]
    pub odom_topic: String,
    /// The goal's topic (RViz's "2D Goal Pose").
    #[arg(long, default_value = "/goal_pose")]
    pub goal_topic: String,
    /// The command's topic.
    #[arg(long, default_value = "/cmd_vel")]
    pub cmd_vel_topic: String,
    /// The status topic (one JSON object per decision).
    #[arg(long, default_value = "/turtlenav/status")]
    pub status_topic: String,
    /// Publish `geometry_msgs/TwistStamped` (Jazzy's navigation stack) instead of `Twist`
    /// (the TurtleBot3 bringup of Humble).
    #[arg(long)]
    pub twist_stamped: bool,
    /// The odometry frame, in which the policy steers; goals in other frames (`map`) are carried
    /// into it through `/tf` and `/tf_static`.
    #[arg(long, default_value = "odom", alias = "goal-frame")]
    pub odom_frame: String,
    /// Seconds a `/tf` transform counts after it arrived (Nav2 AMCL's `transform_tolerance`).
    #[arg(long, default_value_t = 1.0)]
    pub tf_timeout: f64,
    /// Nav2's `FollowPath` action, served in place of Nav2's controller server (docs/ROS2.md,
    /// "Nav2").
    #[arg(long, default_value = "/follow_path")]
    pub follow_path_action: String,
    /// The ROS 2 distribution whose `FollowPath` layout to speak: Jazzy's goal and result have
    /// fields Humble's do not.
    #[arg(long, value_enum, default_value_t = Distro::Humble)]
    pub nav2_distro: Distro,
    /// Path following: the carrot is the first path pose at least this far (m) from the robot.
    #[arg(long, value_parser = positive, default_value_t = FollowSettings::default().lookahead)]
    pub lookahead: f64,
    /// Path following: success within this distance (m) of the path's last pose.
    #[arg(long, value_parser = positive,
          default_value_t = FollowSettings::default().goal_tolerance)]
    pub goal_tolerance: f64,
    /// Path following: the path left must shrink by this much (m)...
    #[arg(long, value_parser = positive,
          default_value_t = FollowSettings::default().required_progress)]
    pub required_progress: f64,
    /// ...within this time (s), or the goal is aborted (FAILED_TO_MAKE_PROGRESS).
    #[arg(long, value_parser = positive, default_value_t = FollowSettings::default().patience)]
    pub progress_patience: f64,
    /// Path following: seconds without a valid command (stale scan or odometry) before the goal
    /// is aborted (NO_VALID_CONTROL).
    #[arg(long, value_parser = positive,
          default_value_t = FollowSettings::default().failure_tolerance)]
    pub failure_tolerance: f64,
    /// Keep DDS on 127.0.0.1 (a node and a simulated robot on one machine; tests). Also on
    /// with `ROS_LOCALHOST_ONLY=1` in the environment, as in ROS 2 Humble.
    #[arg(long)]
    pub localhost_only: bool,
    /// Print every decision to stdout, not only changes of status.
    #[arg(long)]
    pub verbose: bool,
}

/// Why the node stopped with an error.
#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    /// The model file could not be read or used.
    #[error("model {path}: {reason}")]
    Model {
        /// The file.
        path: String,
        /// What is wrong.
        reason: String,
    },
    /// DDS could not be set up.
    #[error(transparent)]
    Dds(#[from] DdsError),
    /// Ctrl-C could not be caught.
    #[error("cannot catch Ctrl-C: {0}")]
    Signal(#[from] ctrlc::Error),
}

/// The command writer of either type.
enum CommandPublisher {
    Plain(Publisher<Twist>),
    Stamped(Publisher<TwistStamped>),
}

impl CommandPublisher {
    fn publish(&self, twist: Twist, stamp: Time) {
        // A full send window (a peer gone) must not stop the loop: the next period tries again.
        let _ = match self {
            Self::Plain(p) => p.publish(twist).map_err(|_| ()),
            Self::Stamped(p) => p
                .publish(TwistStamped {
                    header: Header {
                        stamp,
                        frame_id: "base_link".into(),
                    },
                    twist,
                })
                .map_err(|_| ()),
        };
    }
}

/// Now as a ROS stamp (wall clock).
pub fn wall_stamp() -> Time {
    let since = SystemTime::now()
        .duration_since(SystemTime::UNIX_EPOCH)
        .unwrap_or_default();
    Time::from_seconds(since.as_secs_f64())
}

/// Runs the node until Ctrl-C (or SIGTERM); the last command it sends is a stop.
pub fn run_node(args: &NodeArgs) -> Result<(), NodeError> {
    let model_err = |reason: String| NodeError::Model {
        path: args.model.display().to_string(),
        reason,
    };
    let bytes = std::fs::read(&args.model).map_err(|e| model_err(e.to_string()))?;
    let model = policy_core::Model::from_bytes(&bytes).map_err(|e| model_err(e.to_string()))?;
    let domain_id = match args.domain_id {
        Some(d) => dds::parse_domain_id(&d.to_string())?,
        None => dds::domain_id_from_env()?,
    };
    let settings = NodeSettings {
        odom_frame: args.odom_frame.clone(),
        tf_timeout: args.tf_timeout,
        follow: FollowSettings {
            lookahead: args.lookahead,
            goal_tolerance: args.goal_tolerance,
            required_progress: args.required_progress,
            patience: args.progress_patience,
            failure_tolerance: args.failure_tolerance,
        },
        ..NodeSettings::default()
    };
    let mut core = PolicyNode::new(model, settings);
    let period = Duration::from_secs_f32(core.period());

    let localhost_only =
        args.localhost_only || std::env::var("ROS_LOCALHOST_ONLY").is_ok_and(|v| v.trim() == "1");
    let mut node = dds::node("turtlenav", domain_id, localhost_only)?;
    let inputs = Inputs::open(&mut node, args)?;
    let mut outputs = Outputs::open(&mut node, args)?;

    let (stop_tx, stop_rx) = smol::channel::bounded::<()>(1);
    ctrlc::set_handler(move || {
        let _ = stop_tx.try_send(());
    })?;
    println!(
        "turtlenav-ros2: domain {domain_id}, {} -> {} ({}), model {} ({} state, {:.1} s period)",
        args.scan_topic,
        args.cmd_vel_topic,
        if args.twist_stamped {
            "TwistStamped"
        } else {
            "Twist"
        },
        args.model.display(),
        core.layout().name(),
        core.period(),
    );

    let mut io = Io {
        inputs: &inputs,
        outputs: &mut outputs,
        period,
        stop: &stop_rx,
    };
    match args.nav2_distro {
        Distro::Humble => {
            let mut actions =
                FollowPathServer::<Humble>::open(&mut node, &args.follow_path_action)?;
            smol::block_on(serve(&mut core, &mut io, &mut actions));
        }
        Distro::Jazzy => {
            let mut actions = FollowPathServer::<Jazzy>::open(&mut node, &args.follow_path_action)?;
            smol::block_on(serve(&mut core, &mut io, &mut actions));
        }
    }
    println!(
        "turtlenav-ros2: stopped (robot told to stop); {}",
        serde_json::to_string(&core.counters).unwrap_or_default()
    );
    Ok(())
}

/// The node's readers: scans, odometry, goals, and the transforms of `/tf` and `/tf_static`.
struct Inputs {
    scans: Subscription<LaserScan>,
    odometry: Subscription<Odometry>,
    goals: Subscription<PoseStamped>,
    tf: Subscription<TfMessage>,
    tf_static: Subscription<TfMessage>,
}

impl Inputs {
    fn open(node: &mut Node, args: &NodeArgs) -> Result<Self, DdsError> {
        Ok(Self {
            scans: dds::subscription(node, &args.scan_topic, dds::sensor_qos())?,
            odometry: dds::subscription(node, &args.odom_topic, dds::sensor_qos())?,
            goals: dds::subscription(node, &args.goal_topic, dds::reliable_qos())?,
            tf: dds::subscription(node, "/tf", dds::tf_qos())?,
            tf_static: dds::subscription(node, "/tf_static", dds::tf_static_qos())?,
        })
    }

    /// Takes every transform already received: a goal is carried with the transforms sent before
    /// it, whichever reader the event loop polled first.
    fn take_transforms(&self, core: &mut PolicyNode<'_>, now: &impl Fn() -> f64) {
        for (reader, is_static) in [(&self.tf_static, true), (&self.tf, false)] {
            loop {
                match reader.take() {
                    Ok(Some((message, _))) => core.on_tf(&message, is_static, now()),
                    Ok(None) => break,
                    Err(_) => core.counters.undecodable += 1,
                }
            }
        }
    }

    /// Takes every transform, goal, then odometry sample (each at `now()`) already received:
    /// what was sent before a scan is decided with it.
    fn take_pending(&self, core: &mut PolicyNode<'_>, now: impl Fn() -> f64) {
        self.take_transforms(core, &now);
        loop {
            match self.goals.take() {
                Ok(Some((goal, _))) => take_goal(core, &goal, now()),
                Ok(None) => break,
                Err(_) => core.counters.undecodable += 1,
            }
        }
        loop {
            match self.odometry.take() {
                Ok(Some((odom, _))) => core.on_odometry(&odom, now()),
                Ok(None) => break,
                Err(_) => core.counters.undecodable += 1,
            }
        }
    }
}

/// The node's writers (command, status) and what it last printed.
struct Outputs {
    commands: CommandPublisher,
    status: Publisher<StringMsg>,
    verbose: bool,
    last_shown: Option<(&'static str, Option<crate::StopReason>)>,
}

impl Outputs {
    fn open(node: &mut Node, args: &NodeArgs) -> Result<Self, DdsError> {
        let commands = if args.twist_stamped {
            CommandPublisher::Stamped(dds::publisher(
                node,
                &args.cmd_vel_topic,
                dds::reliable_qos(),
            )?)
        } else {
            CommandPublisher::Plain(dds::publisher(
                node,
                &args.cmd_vel_topic,
                dds::reliable_qos(),
            )?)
        };
        let status = dds::publisher::<StringMsg>(node, &args.status_topic, dds::reliable_qos())?;
        Ok(Self {
            commands,
            status,
            verbose: args.verbose,
            last_shown: None,
        })
    }

    /// Publishes a goal's end on the status topic (`{"follow_path": ...}`) and prints it.
    fn report(&mut self, report: &EndReport) {
        let json = serde_json::json!({ "follow_path": report });
        let _ = self.status.publish(StringMsg {
            data: json.to_string(),
        });
        println!("turtlenav-ros2/follow_path: {json}");
    }

    /// Sends `decision`'s command and status; prints the status when it changed (every one with
    /// `--verbose`).
    fn publish(&mut self, core: &PolicyNode<'_>, decision: &Decision) {
        self.commands
            .publish(decision.twist, decision.stamp.unwrap_or_else(wall_stamp));
        let json = serde_json::json!({ "decision": decision, "counters": core.counters });
        let _ = self.status.publish(StringMsg {
            data: json.to_string(),
        });
        let shown = (decision.status, decision.reason);
        if self.verbose || self.last_shown != Some(shown) {
            println!("turtlenav-ros2/status: {json}");
            self.last_shown = Some(shown);
        }
    }
}

/// What woke the event loop.
enum Event<S, O, G, T> {
    Scan(S),
    Odometry(O),
    Goal(G),
    Tf(T, bool),
    Tick,
    Poll,
    Stop,
}

/// What the event loop reads and writes, besides the action server.
struct Io<'a> {
    inputs: &'a Inputs,
    outputs: &'a mut Outputs,
    period: Duration,
    stop: &'a smol::channel::Receiver<()>,
}

/// The event loop: until `stop` fires, each turn races the next scan, odometry, goal, transform,
/// the period timer, the action poll and the stop; ends after publishing the shutdown's stop.
async fn serve<L: Layout>(
    core: &mut PolicyNode<'_>,
    io: &mut Io<'_>,
    actions: &mut FollowPathServer<L>,
) {
    let clock = Instant::now();
    let now = || clock.elapsed().as_secs_f64();
    let mut next_tick = Instant::now() + io.period;
    let inputs = io.inputs;
    loop {
        let event = async { Event::Scan(inputs.scans.async_take().await) }
            .or(async { Event::Odometry(inputs.odometry.async_take().await) })
            .or(async { Event::Goal(inputs.goals.async_take().await) })
            .or(async { Event::Tf(inputs.tf.async_take().await, false) })
            .or(async { Event::Tf(inputs.tf_static.async_take().await, true) })
            .or(async {
                Timer::at(next_tick).await;
                Event::Tick
            })
            .or(async {
                Timer::after(ACTION_POLL).await;
                Event::Poll
            })
            .or(async {
                let _ = io.stop.recv().await;
                Event::Stop
            })
            .await;
        let decision = match event {
            Event::Scan(Ok((scan, _))) => {
                inputs.take_pending(core, now);
                core.on_scan(&scan, now())
            }
            Event::Odometry(Ok((odom, _))) => {
                core.on_odometry(&odom, now());
                None
            }
            Event::Goal(Ok((goal, _))) => {
                inputs.take_transforms(core, &now);
                take_goal(core, &goal, now());
                None
            }
            Event::Tf(Ok((message, _)), is_static) => {
                core.on_tf(&message, is_static, now());
                None
            }
            Event::Scan(Err(_))
            | Event::Odometry(Err(_))
            | Event::Goal(Err(_))
            | Event::Tf(Err(_), _) => {
                core.counters.undecodable += 1;
                None
            }
            Event::Tick => {
                next_tick += io.period;
                core.on_tick(now())
            }
            Event::Poll => None,
            Event::Stop => {
                let decision = core.shutdown();
                io.outputs.publish(core, &decision);
                if let Some(report) = actions.after_decision(core) {
                    io.outputs.report(&report);
                }
                break;
            }
        };
        if let Some(decision) = decision {
            io.outputs.publish(core, &decision);
            if let Some(report) = actions.after_decision(core) {
                io.outputs.report(&report);
            }
        }
        // Goals are carried with the transforms received before them.
        inputs.take_transforms(core, &now);
        let ended = actions.poll(core, now());
        for report in &ended {
            io.outputs.report(report);
        }
        if !ended.is_empty() && !core.following() {
            // A cancel (or a goal refused as it came) stops the robot now, not at the next scan.
            let halt = core.halt();
            io.outputs.publish(core, &halt);
        }
    }
}

fn take_goal(core: &mut PolicyNode<'_>, goal: &PoseStamped, now: f64) {
    let (x, y) = (goal.pose.position.x, goal.pose.position.y);
    match core.on_goal(goal, now) {
        Ok(true) => println!(
            "turtlenav-ros2/goal: ({x:.2}, {y:.2}) in {}",
            match goal.header.frame_id.as_str() {
                "" => "the odometry frame",
                f => f,
            }
        ),
        Ok(false) => {}
        Err(e) => println!("turtlenav-ros2/goal refused: {e}"),
    }
}
