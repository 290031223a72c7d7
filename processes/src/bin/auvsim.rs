//! `auvsim`: the launcher. Spawns, supervises and tears down the co-sim.
use clap::Parser;

fn main() {
    auvsim_ipc::logging::init();
    std::process::exit(auvsim_launch::main_with(auvsim_launch::Cli::parse()));
}
