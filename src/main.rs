//! The `isac` binary: parse the command line, run, map errors to exit codes
//! (2 for bad input, 130 when interrupted, 1 for a failed run).

use clap::Parser;

#[cfg(feature = "mimalloc")]
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() {
    let cli = isac::app::Cli::parse();
    if let Err(err) = isac::app::execute(cli) {
        eprintln!("isac: error: {err}");
        std::process::exit(err.exit_code());
    }
}
