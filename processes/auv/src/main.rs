//! The auv federate process: one federate over iceoryx2 (see auvsim::ipc::federate_host).
use clap::Parser;

fn main() {
    auvsim::logging::init();
    let args = auvsim::ipc::federate_host::FederateArgs::parse();
    if let Err(e) = auvsim::ipc::federate_host::run(&args) {
        eprintln!("error: {} process: {e:#}", args.role);
        std::process::exit(1);
    }
}
