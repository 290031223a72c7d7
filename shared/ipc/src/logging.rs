//! Logging for every process: `tracing` to stderr, filtered by `RUST_LOG`
//! (default: warnings, with iceoryx2's start-up notes hidden, so a run's
//! output stays its summary).

/// Installs the stderr logger (once per process; later calls do nothing).
pub fn init() {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn,iceoryx2_bb_loggers=error"));
    let _ = tracing_subscriber::fmt().with_env_filter(filter).with_writer(std::io::stderr).try_init();
}
