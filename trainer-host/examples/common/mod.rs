//! What the replay benchmarks share: the full buffer they measure on.

/// A replay buffer filled to the brim, the generalist's once it is full.
#[derive(clap::Args)]
pub struct FullBuffer {
    /// Transitions in the buffer (all filled). Default: 1,000,000 (`buffer_size`).
    #[arg(long, default_value_t = 1_000_000)]
    pub rows: usize,
    /// State values per transition. Default 52 (the state with others' motion).
    #[arg(long, default_value_t = 52)]
    pub state_len: usize,
}
