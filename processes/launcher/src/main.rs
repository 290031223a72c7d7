//! `auvsim`: the launcher. Spawns, supervises and tears down the co-sim.
use clap::Parser;

fn main() {
    auvsim::logging::init();
    std::process::exit(auvsim::launch::main_with(auvsim::launch::Cli::parse()));
}
