//! Nothing of its own: `cargo build -p sim-host-ros2-build` builds and lints sim-host with only
//! its `ros2` feature (tools/test.sh).
