//! `trainer-host`: the command line ([`cli`]), glue over the library's modules.

mod cli;

fn main() -> std::process::ExitCode {
    // SAFETY: first thing in main: one thread, no libtorch call yet.
    unsafe { trainer_host::machine::pin_kernels() };
    cli::run()
}
