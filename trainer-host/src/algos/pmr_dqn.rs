//! PMR-DQN: Deguale et al., "Enhancing Stability and Performance in Mobile Robot Path Planning
//! with PMR-Dueling DQN Algorithm", Sensors 2024, 24(5), 1523.
//!
//! The dueling network of [`super::duel_dqn`] trained from proportional prioritized replay
//! (Schaul et al., "Prioritized Experience Replay", ICLR 2016; [`crate::replay`]): transitions
//! drawn with `P(i) = p_i^alpha / sum_k p_k^alpha`, `p_i = |delta_i| + eps`, the squared TD error
//! weighted by `w_i = (N P(i))^-beta / max_j w_j`. The DQN target ([`super::dqn::target`]).

use super::{AlgoSpec, TargetKind};
use crate::nets::NetKind;

/// PMR-DQN: dueling network, prioritized replay, DQN target.
pub const SPEC: AlgoSpec = AlgoSpec {
    net: NetKind::Dueling,
    prioritized: true,
    target: TargetKind::Dqn,
};
