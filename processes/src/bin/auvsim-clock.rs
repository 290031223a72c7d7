//! `auvsim-clock`: the clock-master process; grants simulated time to the federates.
use clap::Parser;

fn main() {
    auvsim_ipc::logging::init();
    let args = auvsim_ipc::clock_host::ClockArgs::parse();
    if let Err(e) = auvsim_ipc::clock_host::run(&args) {
        // The launcher quotes parts/clock.error in its one error line.
        if !auvsim_ipc::parts::clock_error_path(&args.run_dir).is_file() {
            eprintln!("error: clock: {e:#}");
        }
        std::process::exit(3);
    }
}
