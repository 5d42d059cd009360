//! The demonstrations `imitate` gathers and a later `train --resume --demo-weight W` learns from
//! (DQfD's term, `TrainConfig::demo_weight`): two files in the run folder. Their own module, so
//! the writer (`imitate`) and the reader (`train`) each depend on it and not on each other.

use std::path::Path;

/// The gathered states (normalised, little-endian f32, back to back), in the run folder.
pub const DEMO_STATES_FILE: &str = "demonstrations.f32";
/// Their right answers (a byte each: bit a for action a), in the run folder.
pub const DEMO_GOOD_FILE: &str = "demonstrations.good";

/// The states' file's bytes.
pub fn encode_states(states: &[f32]) -> Vec<u8> {
    states.iter().flat_map(|x| x.to_le_bytes()).collect()
}

/// Reads a run folder's demonstrations: `(states, right answers)`; an error names what is
/// missing or does not fit `state_len` values a state.
pub fn read(run: &Path, state_len: usize) -> Result<(Vec<f32>, Vec<u8>), String> {
    let read = |name: &str| {
        std::fs::read(run.join(name)).map_err(|e| {
            format!(
                "{}: {e} (demo_weight needs the demonstrations `trainer-host imitate` writes)",
                run.join(name).display()
            )
        })
    };
    let (states, good) = (read(DEMO_STATES_FILE)?, read(DEMO_GOOD_FILE)?);
    if states.len() != good.len() * state_len * 4 {
        return Err(format!(
            "{}: {} bytes for {} states of {state_len} values",
            run.join(DEMO_STATES_FILE).display(),
            states.len(),
            good.len()
        ));
    }
    let states = states
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect();
    Ok((states, good))
}
