//! Nothing of its own: `cargo build -p sim-host-bus-build` builds and lints sim-host with only
//! its `bus` feature (tools/test.sh).
