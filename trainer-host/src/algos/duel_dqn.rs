//! Duel DQN: Wang et al., "Dueling Network Architectures for Deep Reinforcement Learning",
//! ICML 2016; the paper's Sec. 2.2, Eq. 3.
//!
//! DQN with the dueling network: a shared 28-64-128 trunk, a value head V(s) and an advantage
//! head A(s, a), combined as `Q(s, a) = V(s) + A(s, a) - mean_a' A(s, a')`
//! ([`crate::nets::QNet::forward`]). Uniform replay and the DQN target ([`super::dqn::target`]).

use super::{AlgoSpec, TargetKind};
use crate::nets::NetKind;

/// Duel DQN: dueling network, uniform replay, DQN target.
pub const SPEC: AlgoSpec = AlgoSpec {
    net: NetKind::Dueling,
    prioritized: false,
    target: TargetKind::Dqn,
};
