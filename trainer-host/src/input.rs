//! What the network sees of an observation: the state of the run's layout
//! (`TrainConfig::state`; policy-core's `StateHistory` builds it from the 28 values and the pose)
//! and its LDS-01 normalisation (`policy_core::Normalisation::default_for_lds01`).
//!
//! The history starts over at every episode's reset ([`NetInput::reset`]), so an episode's states
//! do not depend on the one before it and a checkpoint between episodes resumes exactly. The
//! robot's controller has no reset signal: there the pose's jump at an episode reset starts it
//! over (`policy_core::state::HISTORY_JUMP_M`), which differs only for an episode that ends
//! within 0.1 m of the next one's start.

use policy_core::{
    HISTORY_STATE_LEN, MOTION_COMMANDS_STATE_LEN, MOTION_STATE_LEN, Normalisation, STATE_LEN,
    StateHistory, StateLayout,
};
use sim_host::Observation;

/// One robot's state builder and normalisation.
#[derive(Clone, Debug)]
pub struct NetInput {
    history: StateHistory,
    scale: Vec<f32>,
    offset: Vec<f32>,
}

/// The LDS-01 normalisation of `layout` as slices' worth of scales and offsets.
pub fn default_normalisation(layout: StateLayout) -> (Vec<f32>, Vec<f32>) {
    match layout {
        StateLayout::Paper => {
            let n = Normalisation::<STATE_LEN>::default_for_lds01();
            (n.scale.to_vec(), n.offset.to_vec())
        }
        StateLayout::History => {
            let n = Normalisation::<HISTORY_STATE_LEN>::default_for_lds01();
            (n.scale.to_vec(), n.offset.to_vec())
        }
        StateLayout::Motion => {
            let n = Normalisation::<MOTION_STATE_LEN>::default_for_lds01();
            (n.scale.to_vec(), n.offset.to_vec())
        }
        StateLayout::MotionCommands => {
            let n = Normalisation::<MOTION_COMMANDS_STATE_LEN>::default_for_lds01();
            (n.scale.to_vec(), n.offset.to_vec())
        }
    }
}

fn normalise(scale: &[f32], offset: &[f32], raw: &[f32]) -> Vec<f32> {
    raw.iter()
        .zip(scale.iter().zip(offset))
        .map(|(x, (s, o))| x * s + o)
        .collect()
}

impl NetInput {
    /// States of `layout`, history empty.
    pub fn new(layout: StateLayout) -> Self {
        let (scale, offset) = default_normalisation(layout);
        Self {
            history: StateHistory::new(layout),
            scale,
            offset,
        }
    }

    /// The layout of the states it builds.
    pub fn layout(&self) -> StateLayout {
        self.history.layout()
    }

    /// Starts the history over (an episode's reset).
    pub fn reset(&mut self) {
        self.history.reset();
    }

    /// Records the action sent on the last state, for the layouts that hold the last commands
    /// (`StateHistory::record_command`); call after every action, in order.
    pub fn record_command(&mut self, action: usize) {
        self.history.record_command(action);
    }

    /// The raw state of `obs` (the model's input before its normalisation); call once per
    /// observation, in order.
    pub fn raw<'a>(&'a mut self, obs: &'a Observation) -> &'a [f32] {
        self.history.push(&obs.state, obs.odom)
    }

    /// `raw` normalised (`x * scale + offset`), the learner's input.
    pub fn normalise(&self, raw: &[f32]) -> Vec<f32> {
        normalise(&self.scale, &self.offset, raw)
    }

    /// [`Self::raw`] then [`Self::normalise`].
    pub fn next(&mut self, obs: &Observation) -> Vec<f32> {
        let raw = self.history.push(&obs.state, obs.odom);
        normalise(&self.scale, &self.offset, raw)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_paper_input_is_the_normalisation_of_policy_core() {
        let env_state = sim_host::load_scenario("static").unwrap();
        let mut env = sim_host::Env::new(env_state, sim_host::EnvParams::default());
        let obs = env.reset(3);
        let mut input = NetInput::new(StateLayout::Paper);
        let n = Normalisation::default_for_lds01();
        assert_eq!(input.next(&obs), n.apply(&obs.state).to_vec());
        let mut history = NetInput::new(StateLayout::History);
        let x = history.next(&obs);
        assert_eq!(x.len(), HISTORY_STATE_LEN);
        assert_eq!(x[..STATE_LEN], n.apply(&obs.state)[..]);
        assert!(x[STATE_LEN..].iter().all(|&c| c == 0.0));
    }
}
