//! `trainer-host`: the command line ([`cli`]), glue over the library's modules.

mod cli;

fn main() -> std::process::ExitCode {
    // SAFETY: first thing in main: one thread, no libtorch call yet.
    if let Err(e) = unsafe { trainer_host::machine::pin_kernels() } {
        eprintln!("error: {e}");
        return std::process::ExitCode::FAILURE;
    }
    cli::run()
}
