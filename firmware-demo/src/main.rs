//! `firmware-demo`: the policy controller on a SocketCAN interface (see the crate README).

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::{Context, Result, bail};
use clap::Parser;
use firmware_demo::bus::Clock;
use firmware_demo::controller::{Controller, ControllerConfig};
use firmware_demo::host::{self, HostObserver, MonotonicClock};
use policy_core::Model;

/// The TurtleBot3 policy controller on a CAN bus.
#[derive(Debug, Parser)]
#[command(version, about)]
struct Args {
    /// CAN interface. Default `vcan0` (the bus tests' virtual CAN).
    #[arg(long, default_value = "vcan0")]
    iface: String,
    /// Model file written by `trainer-host export` (or `--write-demo-model`). Required to run.
    #[arg(long)]
    model: Option<PathBuf>,
    /// Write every frame received and sent to this file in `candump -L` format. Default: none.
    #[arg(long)]
    candump: Option<PathBuf>,
    /// Control periods without a complete scan before the safety stop. Default 3 (docs/SPEC.md
    /// sections 17, 20).
    #[arg(long, default_value_t = 3)]
    timeout_periods: u32,
    /// Log every command to stderr. Default: only safety stops and the summary.
    #[arg(long)]
    verbose: bool,
    /// Write the hand-weighted demo model to this file and exit.
    #[arg(long, conflicts_with = "model")]
    write_demo_model: Option<PathBuf>,
}

fn main() -> ExitCode {
    match run(Args::parse()) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("firmware-demo: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(args: Args) -> Result<ExitCode> {
    if let Some(path) = &args.write_demo_model {
        let bytes = firmware_demo::demo::demo_model_bytes().context("writing the demo model")?;
        std::fs::write(path, bytes).with_context(|| format!("writing {}", path.display()))?;
        eprintln!("firmware-demo: demo model written to {}", path.display());
        return Ok(ExitCode::SUCCESS);
    }
    let Some(model_path) = &args.model else {
        bail!("--model is required (or --write-demo-model)");
    };
    let bytes =
        std::fs::read(model_path).with_context(|| format!("reading {}", model_path.display()))?;
    let model =
        Model::from_bytes(&bytes).with_context(|| format!("loading {}", model_path.display()))?;
    eprintln!(
        "firmware-demo: model {} ({:?} head, control period {} s): {}",
        model_path.display(),
        model.head_kind(),
        model.control_period(),
        model.provenance()
    );

    let stop = Arc::new(AtomicBool::new(false));
    {
        let stop = Arc::clone(&stop);
        ctrlc::set_handler(move || stop.store(true, Ordering::Relaxed))
            .context("installing the Ctrl-C handler")?;
    }
    let mut socket =
        host::open(&args.iface).with_context(|| format!("opening CAN interface {}", args.iface))?;
    let mut observer = HostObserver::new(&args.iface, args.candump.as_deref(), args.verbose)
        .context("creating the candump log")?;
    let mut clock = MonotonicClock::default();
    let config = ControllerConfig {
        timeout_periods: args.timeout_periods,
        ..ControllerConfig::default()
    };
    let controller = Controller::new(model, config, clock.now_us());
    eprintln!("firmware-demo: listening on {}", args.iface);
    let controller = host::run(&mut socket, controller, &mut clock, &mut observer, &stop)
        .with_context(|| format!("CAN interface {}", args.iface))?;
    let (status, faults) = controller.counters();
    eprintln!(
        "firmware-demo: stopped: {} replies, scans used {}, dropped {} (mixed {}, incomplete {}, out of order {}), \
         malformed frames {}, timeout stops {}",
        observer.replies,
        status.scans_used,
        status.scans_dropped,
        faults.scans_mixed,
        faults.scans_incomplete,
        faults.segments_out_of_order,
        status.frames_malformed,
        faults.timeout_stops
    );
    if let Some((median, p99, max)) = observer.processing_summary() {
        eprintln!(
            "firmware-demo: scan -> command in the controller: median {median} us, p99 {p99} us, max {max} us ({} commands)",
            observer.processing_us.len()
        );
    }
    Ok(ExitCode::SUCCESS)
}
