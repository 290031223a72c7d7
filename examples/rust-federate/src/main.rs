//! `tidal-ocean`: an ocean federate written outside the auvsim workspace,
//! with only the model crate (`auvsim-core`) and the transport crate
//! (`auvsim-ipc`). It plays the `ocean` role of a co-sim run:
//!
//! ```sh
//! CARGO_TARGET_DIR=target cargo build --release --manifest-path examples/rust-federate/Cargo.toml
//! ./target/release/auvsim run configs/scripted-current.toml \
//!     --federate ocean="./target/release/tidal-ocean --tidal-amplitude 0.2"
//! ```
//!
//! The launcher appends its own arguments (`--run-dir --prefix --wait --role
//! --incarnation`); this program's flags come first.
//!
//! **The current.** A tide along an axis at angle θ (`--tidal-axis`, degrees
//! counter-clockwise from +x), whose speed varies in time and across the
//! channel: u(p, t) = U (1 + G c(p)) cos(2π t / T), with U
//! (`--tidal-amplitude`, m/s), T (`--tidal-period`, s), G
//! (`--tidal-gradient`, 1/km) and c(p) the cross-axis coordinate of p
//! (p · (−sin θ, cos θ), km). Simulated time 0 is high water's flood peak.
//! An AUV that surfaces is displaced by the integral of u over its dive,
//! along the straight path it flew: the `Surfacing` message carries the dive
//! (`from`, `target`, `dive_us`; it began at `sent − dive_us`). The tide is
//! added to the scenario's own `[current]` (none, Gaussian or scripted),
//! which the model crate computes exactly as the built-in ocean does.
//!
//! **`--tidal-amplitude 0` is the built-in ocean**, byte for byte (the same
//! `episodes.csv` and trace hash on any scenario): no tide is computed and
//! no `tide` event traced (`tests/federation_rust.rs` checks this).

use auvsim_core::federate::{Federate, Outbox};
use auvsim_core::ids::Role;
use auvsim_core::msg::{Body, Envelope, Pos};
use auvsim_core::scenario::Scenario;
use auvsim_core::stats::{FedStats, OceanStats};
use auvsim_core::time::{Instant, Micros};
use auvsim_ipc::federate_host::{main_with, FederateArgs};
use clap::Parser;
use std::f64::consts::TAU;
use std::sync::Arc;

/// This program's flags, then the co-sim's.
#[derive(Parser)]
#[command(name = "tidal-ocean", about = "An auvsim ocean with a tidal current (examples/rust-federate)")]
struct Cli {
    /// Peak tidal speed U, m/s (0: no tide, the built-in ocean exactly).
    #[arg(long, allow_negative_numbers = true, value_name = "M_PER_S", default_value_t = 0.1, value_parser = amplitude)]
    tidal_amplitude: f64,
    /// Tidal period T, s (the default is the M2 tide, 12.42 h).
    #[arg(long, allow_negative_numbers = true, value_name = "S", default_value_t = 44_714.0, value_parser = period)]
    tidal_period: f64,
    /// Direction of the flood, degrees counter-clockwise from +x.
    #[arg(long, allow_negative_numbers = true, value_name = "DEG", default_value_t = 0.0, value_parser = finite)]
    tidal_axis: f64,
    /// Cross-channel gradient G, 1/km: the speed is U (1 + G c) at cross-axis coordinate c.
    #[arg(long, allow_negative_numbers = true, value_name = "PER_KM", default_value_t = 0.0, value_parser = gradient)]
    tidal_gradient: f64,
    #[command(flatten)]
    cosim: FederateArgs,
}

fn finite(s: &str) -> Result<f64, String> {
    let v: f64 = s.parse().map_err(|_| format!("`{s}` is not a number"))?;
    v.is_finite().then_some(v).ok_or_else(|| format!("`{s}` is not finite"))
}

fn amplitude(s: &str) -> Result<f64, String> {
    let v = finite(s)?;
    (0.0..=20.0).contains(&v).then_some(v).ok_or_else(|| format!("{v} m/s is outside 0–20 m/s"))
}

fn period(s: &str) -> Result<f64, String> {
    let v = finite(s)?;
    (v >= 1.0).then_some(v).ok_or_else(|| format!("{v} s is shorter than 1 s"))
}

fn gradient(s: &str) -> Result<f64, String> {
    let v = finite(s)?;
    (v.abs() <= 100.0).then_some(v).ok_or_else(|| format!("{v} per km is outside ±100 per km"))
}

/// The tide: u(p, t) = U (1 + G c(p)) cos(ω t) along `axis`.
#[derive(Clone, Copy, Debug)]
struct Tide {
    /// U, km/s.
    speed_km_s: f64,
    /// ω = 2π / T, rad/s.
    omega: f64,
    /// Unit vector of the flood.
    axis: [f64; 2],
    /// G, 1/km.
    gradient: f64,
}

impl Tide {
    fn new(cli: &Cli) -> Self {
        let theta = cli.tidal_axis.to_radians();
        Tide {
            speed_km_s: cli.tidal_amplitude / 1000.0,
            omega: TAU / cli.tidal_period,
            axis: [theta.cos(), theta.sin()],
            gradient: cli.tidal_gradient,
        }
    }

    /// The displacement (km) of a dive along the straight path `from` →
    /// `target` that ends at `end_us` and took `dive_us`.
    ///
    /// With τ the time into the dive (0 … D) and c(τ) = c0 + k τ the
    /// cross-axis coordinate along the path, the integral of
    /// U (1 + G c0 + G k τ) cos(φ0 + ω τ) is
    /// U [(1 + G c0)(sin φ1 − sin φ0) / ω + G k (D sin φ1 / ω + (cos φ1 − cos φ0) / ω²)],
    /// φ0 = ω t0, φ1 = ω (t0 + D). Without a gradient: U (sin φ1 − sin φ0) / ω.
    fn displacement(&self, from: Pos, target: Pos, end_us: Micros, dive_us: Micros) -> [f64; 2] {
        let (w, d) = (self.omega, dive_us as f64 / 1e6);
        let (phi0, phi1) = (w * (end_us - dive_us) as f64 / 1e6, w * end_us as f64 / 1e6);
        let across = [-self.axis[1], self.axis[0]];
        let c0 = from.x * across[0] + from.y * across[1];
        let mut along = (1.0 + self.gradient * c0) * (phi1.sin() - phi0.sin()) / w;
        if self.gradient != 0.0 && d > 0.0 {
            let k = ((target.x - from.x) * across[0] + (target.y - from.y) * across[1]) / d;
            along += self.gradient * k * (d * phi1.sin() / w + (phi1.cos() - phi0.cos()) / (w * w));
        }
        let s = self.speed_km_s * along;
        [s * self.axis[0], s * self.axis[1]]
    }
}

/// The ocean: the scenario's current (as the built-in ocean), plus the tide.
struct TidalOcean {
    scenario: Arc<Scenario>,
    /// `None` with amplitude 0.
    tide: Option<Tide>,
    episode: u32,
    stats: OceanStats,
}

impl Federate for TidalOcean {
    fn begin_episode(&mut self, episode: u32, _out: &mut Outbox) {
        self.episode = episode;
        self.stats = OceanStats::default();
    }

    fn advance(&mut self, inbox: &[Envelope], out: &mut Outbox) {
        for m in inbox {
            let Body::Surfacing { target, count, from, dive_us } = m.body else { continue };
            let Role::Auv(auv) = Role::of(m.from) else { continue };
            let mut d = self.scenario.current.displacement(self.scenario.seed, self.episode, auv, count);
            if let Some(tide) = &self.tide {
                let [tx, ty] = tide.displacement(from, target, m.sent.us, dive_us);
                out.trace("tide", || {
                    format!(
                        "auv:{auv} surfacing #{count} dive {}..{} us from ({:.6}, {:.6}) to ({:.6}, {:.6}): \
                         tide ({tx:.9}, {ty:.9}) km",
                        m.sent.us - dive_us,
                        m.sent.us,
                        from.x,
                        from.y,
                        target.x,
                        target.y
                    )
                });
                d.x += tx;
                d.y += ty;
            }
            self.stats.surfacings += 1;
            // The built-in ocean's event, word for word.
            out.trace("current", || format!("auv:{auv} surfacing #{count} displaced by ({:.6}, {:.6}) km", d.x, d.y));
            out.send(m.from, Body::Surfaced { position: Pos { x: target.x + d.x, y: target.y + d.y } });
        }
    }

    fn next_event(&self) -> Option<Instant> {
        None
    }

    fn episode_stats(&self) -> FedStats {
        FedStats::Ocean(self.stats.clone())
    }
}

fn main() {
    let cli = Cli::parse();
    if cli.cosim.role != Role::Ocean {
        eprintln!("error: --role: tidal-ocean plays the ocean, not {}", cli.cosim.role);
        std::process::exit(2);
    }
    let tide = (cli.tidal_amplitude > 0.0).then(|| Tide::new(&cli));
    main_with(&cli.cosim, move |_role, scenario| {
        Box::new(TidalOcean { scenario, tide, episode: 0, stats: OceanStats::default() })
    });
}
