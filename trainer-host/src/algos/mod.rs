//! The four algorithms of docs/SPEC.md section 6, one file each. An algorithm is a choice of
//! network, replay and TD target ([`AlgoSpec`]); the shared update that uses them is
//! [`crate::learner::Learner::update`].

pub mod dqn;
pub mod duel_dqn;
pub mod per_d2mqn;
pub mod pmr_dqn;

use crate::config::Algo;
use crate::nets::NetKind;

/// Which TD target an algorithm regresses on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TargetKind {
    /// `r + g(1-d) max_a' q'(s', a')` ([`dqn::target`]).
    Dqn,
    /// The Munchausen target ([`per_d2mqn::target`]).
    Munchausen,
}

/// What defines an algorithm.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct AlgoSpec {
    /// The Q-network's head.
    pub net: NetKind,
    /// Prioritized (true) or uniform replay.
    pub prioritized: bool,
    /// The TD target.
    pub target: TargetKind,
}

impl Algo {
    /// Network, replay and target of this algorithm (docs/SPEC.md section 6 table).
    pub fn spec(self) -> AlgoSpec {
        match self {
            Algo::Dqn => dqn::SPEC,
            Algo::DuelDqn => duel_dqn::SPEC,
            Algo::PmrDqn => pmr_dqn::SPEC,
            Algo::PerD2mqn => per_d2mqn::SPEC,
        }
    }
}
