//! `trainer-host`: the command line ([`cli`]), glue over the library's modules.

mod cli;

fn main() -> std::process::ExitCode {
    cli::run()
}
