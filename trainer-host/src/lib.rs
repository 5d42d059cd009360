//! DQN-family trainer on libtorch (filled by the trainer issue).
