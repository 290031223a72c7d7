//! `auvsim-bridge`: runs one federate on another host over zenoh
//! (docs/DISTRIBUTED.md). `serve` on the other host, `connect` here as the
//! role's outside-federate command.

use auvsim_bridge::{far, near, serve, Failure};
use clap::{Parser, Subcommand};
use std::path::PathBuf;

#[derive(Parser)]
#[command(name = "auvsim-bridge", about = "Runs one federate of an auvsim co-sim on another host over zenoh (TCP).")]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// On the other host: wait for sessions and run the federate for each.
    Serve {
        /// The endpoint to listen on, tcp/ADDR:PORT.
        #[arg(long)]
        listen: String,
        /// The federate's command (default: auvsim-federate beside this
        /// binary); the role's arguments are appended. Only this host chooses it.
        #[arg(long)]
        command: Option<String>,
        /// Folder for the sessions' run folders (default: a fresh one in the temp dir).
        #[arg(long)]
        work: Option<PathBuf>,
        /// Serve one session, then exit with its status.
        #[arg(long)]
        once: bool,
    },
    /// On this host, as the role's command: `--federate auv:2='auvsim-bridge connect tcp/HOST:PORT'`.
    Connect {
        /// The far side's endpoint, tcp/HOST:PORT.
        endpoint: String,
        #[command(flatten)]
        fed: auvsim_ipc::federate_host::FederateArgs,
    },
    /// One session (started by `serve`).
    #[command(hide = true)]
    Session {
        #[arg(long)]
        listen: String,
        #[arg(long)]
        command: String,
        #[arg(long)]
        work: PathBuf,
        #[arg(long)]
        prefix: String,
    },
}

fn main() {
    let cli = Cli::parse();
    let (out, error_file) = match cli.cmd {
        Cmd::Serve { listen, command, work, once } => {
            (serve::run(&serve::ServeArgs { listen, command, work, once }), None)
        }
        Cmd::Connect { endpoint, fed } => {
            let path = auvsim_ipc::parts::federate_error_path(&fed.run_dir, fed.role, fed.incarnation);
            (near::run(&endpoint, &fed), Some(path))
        }
        Cmd::Session { listen, command, work, prefix } => {
            (far::run(&far::SessionArgs { listen, command, work, prefix }), None)
        }
    };
    if let Err(f) = out {
        report(&f, error_file);
        std::process::exit(f.code());
    }
}

/// A federate's failure goes to its error file, which the launcher quotes;
/// the rest to stderr.
fn report(f: &Failure, error_file: Option<PathBuf>) {
    // The parts folder may not exist yet (a refusal before any federate wrote).
    let written = error_file.is_some_and(|p| {
        p.parent().is_some_and(|d| std::fs::create_dir_all(d).is_ok()) && std::fs::write(p, f.message()).is_ok()
    });
    if !written {
        eprintln!("error: {}", f.message());
    }
}
