//! ROS 2 over DDS with `ros2-client` (RustDDS): the participant, the TurtleBot3's topics and
//! their QoS, shared by the node and by `sim-host ros2-robot`.
//!
//! QoS (as the TurtleBot3 bringup needs it): sensor topics (`/scan`, `/odom`) are read *best
//! effort*, which matches a best-effort and a reliable writer alike; commands, goals and the
//! status are written and read *reliable*, volatile, keep last 10 (the default of `rclcpp`'s
//! `QoS(10)` that `turtlebot3_node` subscribes `/cmd_vel` with and RViz publishes goals with).

use std::net::Ipv4Addr;

use ros2_client::dds::rustdds::DomainParticipantBuilder;
use ros2_client::qos::{Durability, History, WhenFull};
use ros2_client::{
    Context, ContextOptions, MessageTypeName, Name, Node, NodeName, NodeOptions, Publisher,
    QosProfile, Subscription,
};
use serde::Serialize;
use serde::de::DeserializeOwned;

use crate::msgs::MsgType;

/// Largest ROS domain id on Linux (the DDS port formula leaves room for 232).
pub const MAX_DOMAIN_ID: u16 = 232;

/// Why DDS could not be set up.
#[derive(Debug, thiserror::Error)]
pub enum DdsError {
    /// `ROS_DOMAIN_ID` is not a domain id.
    #[error("ROS_DOMAIN_ID={0:?}: must be an integer in 0..={MAX_DOMAIN_ID}")]
    DomainId(String),
    /// A topic name ROS does not accept.
    #[error("topic {name:?}: {reason}")]
    TopicName {
        /// The name.
        name: String,
        /// What is wrong.
        reason: String,
    },
    /// The participant, node, topic, reader or writer could not be created.
    #[error("DDS: {0}")]
    Create(String),
}

/// The domain id from `ROS_DOMAIN_ID` (0 when unset or empty, as ROS 2 does).
pub fn domain_id_from_env() -> Result<u16, DdsError> {
    match std::env::var("ROS_DOMAIN_ID") {
        Err(_) => Ok(0),
        Ok(s) if s.trim().is_empty() => Ok(0),
        Ok(s) => parse_domain_id(&s),
    }
}

/// A domain id, checked.
pub fn parse_domain_id(text: &str) -> Result<u16, DdsError> {
    text.trim()
        .parse::<u16>()
        .ok()
        .filter(|&d| d <= MAX_DOMAIN_ID)
        .ok_or_else(|| DdsError::DomainId(text.to_owned()))
}

fn create_err(e: impl std::fmt::Debug) -> DdsError {
    DdsError::Create(format!("{e:?}"))
}

/// A ROS 2 node on `domain_id`. `localhost_only` keeps DDS traffic on 127.0.0.1 (tests, one
/// machine demos: no discovery packets on the real network).
pub fn node(name: &str, domain_id: u16, localhost_only: bool) -> Result<Node, DdsError> {
    let context = if localhost_only {
        let participant = DomainParticipantBuilder::new(domain_id)
            .with_only_networks([Ipv4Addr::LOCALHOST])
            .build()
            .map_err(create_err)?;
        Context::from_domain_participant(participant).map_err(create_err)?
    } else {
        Context::with_options(ContextOptions::new().domain_id(domain_id)).map_err(create_err)?
    };
    let name = NodeName::new("/", name).map_err(create_err)?;
    context
        .new_node(name, NodeOptions::new().enable_rosout(false))
        .map_err(create_err)
}

/// Best effort, volatile, keep last 5: how the node reads `/scan` and `/odom`.
pub fn sensor_qos() -> QosProfile {
    QosProfile::subscription_default()
        .reliability_best_effort()
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth: 5 })
}

/// Reliable, volatile, keep last 10: commands, goals, status (and, lock-step, the simulated
/// robot's sensors, so that no period is lost).
pub fn reliable_qos() -> QosProfile {
    QosProfile::publisher_default()
        .reliability_reliable(WhenFull::DEFAULT)
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth: 10 })
}

/// `/tf` as tf2's listener takes it: reliable, volatile, keep last 100.
pub fn tf_qos() -> QosProfile {
    QosProfile::subscription_default()
        .reliability_reliable(WhenFull::DEFAULT)
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth: 100 })
}

/// `/tf_static` as tf2's static listener takes it: reliable, transient local (a late joiner still
/// gets the transforms sent once), keep last 100: a message has no key, so the depth is shared by
/// every static broadcaster a late joiner hears at once.
pub fn tf_static_qos() -> QosProfile {
    QosProfile::subscription_default()
        .reliability_reliable(WhenFull::DEFAULT)
        .durability(Durability::TransientLocal)
        .history(History::KeepLast { depth: 100 })
}

/// An action's status topic as `rclcpp_action` writes it: reliable, transient local (a late
/// client still hears the goals' states), keep last 1.
pub fn action_status_qos() -> QosProfile {
    QosProfile::publisher_default()
        .reliability_reliable(WhenFull::DEFAULT)
        .durability(Durability::TransientLocal)
        .history(History::KeepLast { depth: 1 })
}

/// A topic's or an action's name, checked as ROS checks it.
pub fn parse_name(name: &str) -> Result<Name, DdsError> {
    Name::parse(name).map_err(|e| DdsError::TopicName {
        name: name.to_owned(),
        reason: format!("{e:?}"),
    })
}

fn topic<M: MsgType>(
    node: &mut Node,
    name: &str,
    qos: &QosProfile,
) -> Result<ros2_client::dds::rustdds::Topic, DdsError> {
    let parsed = parse_name(name)?;
    node.create_topic(&parsed, MessageTypeName::new(M::PACKAGE, M::NAME), qos)
        .map_err(create_err)
}

/// A reader of `M` on topic `name`.
pub fn subscription<M: MsgType + DeserializeOwned + 'static>(
    node: &mut Node,
    name: &str,
    qos: QosProfile,
) -> Result<Subscription<M>, DdsError> {
    let t = topic::<M>(node, name, &qos)?;
    node.create_subscription::<M>(&t, Some(qos))
        .map_err(create_err)
}

/// A writer of `M` on topic `name`.
pub fn publisher<M: MsgType + Serialize>(
    node: &mut Node,
    name: &str,
    qos: QosProfile,
) -> Result<Publisher<M>, DdsError> {
    let t = topic::<M>(node, name, &qos)?;
    node.create_publisher::<M>(&t, Some(qos))
        .map_err(create_err)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn domain_ids_are_checked() {
        assert_eq!(parse_domain_id("0").unwrap(), 0);
        assert_eq!(parse_domain_id(" 42 ").unwrap(), 42);
        for bad in ["-1", "233", "abc", "1.5"] {
            let e = parse_domain_id(bad).unwrap_err().to_string();
            assert!(e.contains("0..=232"), "{e}");
        }
    }
}
