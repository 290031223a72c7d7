//! The timing record of a run (`timing.json`, `timing.png`): where the wall
//! time went. Per process: busy and waiting wall time, and CPU time; per
//! clock round: wall latency; per service: messages and bytes; and simulated
//! time over wall time. Wall time is measured here and only here: none of it
//! reaches a result.

use serde::{Deserialize, Serialize};

/// Bins per decade of the latency histogram (percentiles are read off it:
/// within 10^(1/40) ≈ 6 % of the true value).
pub const BINS_PER_DECADE: usize = 40;
/// The histogram spans 0.1 µs to 100 s.
const LOW_US: f64 = 0.1;
const DECADES: usize = 9;

/// A mergeable histogram of wall latencies (µs), log-spaced.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LatencyHistogram {
    pub counts: Vec<u64>,
    pub count: u64,
    pub sum_us: f64,
    pub max_us: f64,
}

impl Default for LatencyHistogram {
    fn default() -> Self {
        LatencyHistogram { counts: vec![0; DECADES * BINS_PER_DECADE], count: 0, sum_us: 0.0, max_us: 0.0 }
    }
}

impl LatencyHistogram {
    fn bin(us: f64) -> usize {
        let k = ((us.max(LOW_US) / LOW_US).log10() * BINS_PER_DECADE as f64).floor() as usize;
        k.min(DECADES * BINS_PER_DECADE - 1)
    }

    /// The lower edge of bin `k`, µs.
    pub fn edge(k: usize) -> f64 {
        LOW_US * 10f64.powf(k as f64 / BINS_PER_DECADE as f64)
    }

    pub fn add(&mut self, us: f64) {
        self.counts[Self::bin(us)] += 1;
        self.count += 1;
        self.sum_us += us;
        self.max_us = self.max_us.max(us);
    }

    pub fn merge(&mut self, other: &LatencyHistogram) {
        for (a, b) in self.counts.iter_mut().zip(&other.counts) {
            *a += b;
        }
        self.count += other.count;
        self.sum_us += other.sum_us;
        self.max_us = self.max_us.max(other.max_us);
    }

    /// The `p` quantile (0..1), as the geometric middle of its bin.
    pub fn quantile(&self, p: f64) -> f64 {
        if self.count == 0 {
            return 0.0;
        }
        let target = (p * self.count as f64).ceil().max(1.0) as u64;
        let mut seen = 0;
        for (k, c) in self.counts.iter().enumerate() {
            seen += c;
            if seen >= target {
                return (Self::edge(k) * Self::edge(k + 1)).sqrt().min(self.max_us);
            }
        }
        self.max_us
    }

    pub fn stats(&self) -> LatencyStats {
        LatencyStats {
            count: self.count,
            mean_us: if self.count > 0 { self.sum_us / self.count as f64 } else { 0.0 },
            p50_us: self.quantile(0.5),
            p90_us: self.quantile(0.9),
            p99_us: self.quantile(0.99),
            max_us: self.max_us,
            histogram: self
                .counts
                .iter()
                .enumerate()
                .filter(|(_, c)| **c > 0)
                .map(|(k, c)| Bin { from_us: Self::edge(k), to_us: Self::edge(k + 1), count: *c })
                .collect(),
        }
    }
}

/// One histogram bin of `timing.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Bin {
    pub from_us: f64,
    pub to_us: f64,
    pub count: u64,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct LatencyStats {
    pub count: u64,
    pub mean_us: f64,
    pub p50_us: f64,
    pub p90_us: f64,
    pub p99_us: f64,
    pub max_us: f64,
    /// The non-empty bins.
    pub histogram: Vec<Bin>,
}

/// Where one process's wall time went.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ProcessTiming {
    pub name: String,
    /// Wall time handling grants (federates) or scheduling rounds (clock).
    pub busy_s: f64,
    /// Wall time waiting for the next grant (federates) or for reports (clock).
    pub wait_s: f64,
    /// CPU time (user + system) of the process, from /proc (Linux).
    pub cpu_s: Option<f64>,
}

/// Messages and bytes through one service.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ServiceTraffic {
    pub name: String,
    pub messages: u64,
    pub bytes: u64,
}

/// `--rt-factor`: how well the run kept simulated time at F × wall time.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct RealTime {
    pub factor: f64,
    /// Simulated seconds of the paced episodes over F: the wall time pacing aims at.
    pub target_wall_s: f64,
    /// Wall time the paced episodes took.
    pub paced_wall_s: f64,
    /// How far behind its target a grant was, at worst.
    pub max_lag_s: f64,
    /// Grants that came more than 1 ms late.
    pub late_grants: u64,
    pub paced_grants: u64,
}

/// `timing.json`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TimingReport {
    pub transport: String,
    pub wait_mode: Option<String>,
    pub wall_time_s: f64,
    /// Σ over episodes of the episode's last simulated instant (its team completion).
    pub simulated_time_s: f64,
    pub sim_to_wall: f64,
    pub clock_rounds: u64,
    pub round_latency_us: LatencyStats,
    pub processes: Vec<ProcessTiming>,
    pub services: Vec<ServiceTraffic>,
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub realtime: Option<RealTime>,
}

/// What a transport measured, before the run's outputs are known.
#[derive(Clone, Debug, Default)]
pub struct Measured {
    pub processes: Vec<ProcessTiming>,
    pub round_histogram: LatencyHistogram,
    pub realtime: Option<RealTime>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_come_within_a_bin_of_the_truth() {
        let mut h = LatencyHistogram::default();
        for k in 1..=1000 {
            h.add(k as f64);
        }
        let s = h.stats();
        assert_eq!(s.count, 1000);
        assert!((s.mean_us - 500.5).abs() < 1e-9);
        for (q, truth) in [(s.p50_us, 500.0), (s.p90_us, 900.0), (s.p99_us, 990.0)] {
            assert!((q / truth - 1.0).abs() < 0.06, "{q} vs {truth}");
        }
        assert_eq!(s.max_us, 1000.0);
        let mut two = LatencyHistogram::default();
        two.merge(&h);
        two.merge(&h);
        assert_eq!(two.count, 2000);
        assert_eq!(two.quantile(0.5), h.quantile(0.5));
    }
}
