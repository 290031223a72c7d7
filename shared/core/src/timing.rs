//! The timing record of a run (`timing.json`, `timing.png`): where the wall
//! time went. Per process: busy and waiting wall time, and CPU time; per
//! clock round: wall latency; per service: messages and bytes; and simulated
//! time over wall time. Wall time is measured here and only here: none of it
//! reaches a result.

use serde::{Deserialize, Serialize};

/// Bins per decade of the histogram `timing.json` lists (and
/// `timing.png` draws); percentiles come from the full-resolution record.
pub const BINS_PER_DECADE: usize = 10;
/// The record spans 1 ns to 100 s, with 3 significant digits (0.1 %).
const HIGH_NS: u64 = 100_000_000_000;
const SIGNIFICANT_DIGITS: u8 = 3;

/// A mergeable record of wall latencies (µs): an HDR histogram (Gil Tene's
/// HdrHistogram, the `hdrhistogram` crate) with 0.1 % resolution from 1 ns
/// to 100 s, plus the exact count, sum and maximum. Every percentile the
/// project prints (`timing.json`, `summary.json`, `bench`) is read off one
/// of these, so they agree. It travels between processes in the HDR V2
/// encoding (hex), so a clock's record merges with any other.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LatencyHistogram {
    /// The full-resolution record, ns.
    #[serde(with = "hdr_hex")]
    pub hdr: hdrhistogram::Histogram<u64>,
    /// Samples recorded.
    pub count: u64,
    /// Sum of the samples, µs.
    pub sum_us: f64,
    /// The largest sample, µs.
    pub max_us: f64,
}

impl Default for LatencyHistogram {
    fn default() -> Self {
        LatencyHistogram {
            hdr: hdrhistogram::Histogram::new_with_bounds(1, HIGH_NS, SIGNIFICANT_DIGITS).expect("valid bounds"),
            count: 0,
            sum_us: 0.0,
            max_us: 0.0,
        }
    }
}

mod hdr_hex {
    use hdrhistogram::serialization::{Deserializer, Serializer, V2Serializer};
    use hdrhistogram::Histogram;

    pub(crate) fn serialize<S: serde::Serializer>(h: &Histogram<u64>, s: S) -> Result<S::Ok, S::Error> {
        let mut bytes = Vec::new();
        V2Serializer::new().serialize(h, &mut bytes).map_err(serde::ser::Error::custom)?;
        s.serialize_str(&hex::encode(bytes))
    }

    pub(crate) fn deserialize<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Histogram<u64>, D::Error> {
        let text: String = serde::Deserialize::deserialize(d)?;
        let bytes = hex::decode(text).map_err(serde::de::Error::custom)?;
        Deserializer::new().deserialize(&mut bytes.as_slice()).map_err(serde::de::Error::custom)
    }
}

impl LatencyHistogram {
    /// A record of the given samples (µs).
    pub fn of(samples: &[f64]) -> Self {
        let mut h = LatencyHistogram::default();
        samples.iter().for_each(|us| h.add(*us));
        h
    }

    /// Records one sample, µs (clamped to 1 ns ..= 100 s in the histogram; exact in count, sum and maximum).
    pub fn add(&mut self, us: f64) {
        let ns = (us * 1000.0).round();
        let ns = if ns.is_finite() { ns.clamp(1.0, HIGH_NS as f64) as u64 } else { HIGH_NS };
        self.hdr.saturating_record(ns);
        self.count += 1;
        self.sum_us += us;
        self.max_us = self.max_us.max(us);
    }

    /// Adds another record's samples to this one.
    pub fn merge(&mut self, other: &LatencyHistogram) {
        // Same bounds on both sides: adding cannot fail.
        let _ = self.hdr.add(&other.hdr);
        self.count += other.count;
        self.sum_us += other.sum_us;
        self.max_us = self.max_us.max(other.max_us);
    }

    /// The `p` quantile (0..1), µs, within 0.1 %; never above the maximum.
    pub fn quantile(&self, p: f64) -> f64 {
        if self.count == 0 {
            return 0.0;
        }
        (self.hdr.value_at_quantile(p) as f64 / 1000.0).min(self.max_us)
    }

    /// p50, p90, p99 and max, µs (the form `bench` prints).
    pub fn percentiles(&self) -> Option<[f64; 4]> {
        (self.count > 0).then(|| [self.quantile(0.5), self.quantile(0.9), self.quantile(0.99), self.max_us])
    }

    /// The summary `timing.json` lists: count, mean, percentiles and bins.
    pub fn stats(&self) -> LatencyStats {
        let step = 10f64.powf(1.0 / BINS_PER_DECADE as f64);
        let mut from_us = 0.0;
        let mut histogram = Vec::new();
        if self.count > 0 {
            for v in self.hdr.iter_log(1000, step) {
                let to_us = v.value_iterated_to() as f64 / 1000.0;
                if from_us == 0.0 {
                    from_us = to_us / step; // the first bin: one step wide, like the rest
                }
                if v.count_since_last_iteration() > 0 {
                    histogram.push(Bin { from_us, to_us, count: v.count_since_last_iteration() });
                }
                from_us = to_us;
            }
        }
        LatencyStats {
            count: self.count,
            mean_us: if self.count > 0 { self.sum_us / self.count as f64 } else { 0.0 },
            p50_us: self.quantile(0.5),
            p90_us: self.quantile(0.9),
            p99_us: self.quantile(0.99),
            max_us: self.max_us,
            histogram,
        }
    }
}

/// One histogram bin of `timing.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Bin {
    /// Lower edge, µs.
    pub from_us: f64,
    /// Upper edge, µs.
    pub to_us: f64,
    /// Samples in the bin.
    pub count: u64,
}

/// A summary of a [`LatencyHistogram`] as `timing.json` lists it.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct LatencyStats {
    /// Samples.
    pub count: u64,
    /// Mean, µs (0 with no sample).
    pub mean_us: f64,
    /// Median, µs.
    pub p50_us: f64,
    /// 90th percentile, µs.
    pub p90_us: f64,
    /// 99th percentile, µs.
    pub p99_us: f64,
    /// Largest sample, µs.
    pub max_us: f64,
    /// The non-empty bins.
    pub histogram: Vec<Bin>,
}

/// Where one process's wall time went.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ProcessTiming {
    /// The process: `clock`, or the federate's role (`auv:2`).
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
    /// The service's name (`grant`, `handover`, `inbox/…`, …).
    pub name: String,
    /// Samples sent through it.
    pub messages: u64,
    /// Bytes: `messages` × the size of one element (`Envelope`, `GrantEntry` or `Report`).
    pub bytes: u64,
}

/// `--rt-factor`: how well the run kept simulated time at F × wall time.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct RealTime {
    /// F, the factor asked for: simulated seconds per wall second.
    pub factor: f64,
    /// Simulated seconds of the paced episodes over F: the wall time pacing aims at.
    pub target_wall_s: f64,
    /// Wall time the paced episodes took.
    pub paced_wall_s: f64,
    /// How far behind its target a grant was, at worst.
    pub max_lag_s: f64,
    /// Grants that came more than 1 ms late.
    pub late_grants: u64,
    /// Grants paced.
    pub paced_grants: u64,
}

/// `timing.json`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TimingReport {
    /// The transport that ran it: `iceoryx2` or `inproc`.
    pub transport: String,
    /// The iceoryx2 wait mode (`spin`, …); none for the in-process transport.
    pub wait_mode: Option<String>,
    /// Wall time of the run, s.
    pub wall_time_s: f64,
    /// Σ over episodes of the episode's last simulated instant (its team completion).
    pub simulated_time_s: f64,
    /// `simulated_time_s` / `wall_time_s`.
    pub sim_to_wall: f64,
    /// Rounds the clock ran.
    pub clock_rounds: u64,
    /// Wall latency of a clock round, µs.
    pub round_latency_us: LatencyStats,
    /// Per process: busy, waiting and CPU time.
    pub processes: Vec<ProcessTiming>,
    /// Per service: messages and bytes.
    pub services: Vec<ServiceTraffic>,
    /// Pacing, with `--rt-factor` only.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub realtime: Option<RealTime>,
}

/// What a transport measured, before the run's outputs are known.
#[derive(Clone, Debug, Default)]
pub struct Measured {
    /// Per process: busy, waiting and CPU time.
    pub processes: Vec<ProcessTiming>,
    /// Wall latency of the clock's rounds, µs.
    pub round_histogram: LatencyHistogram,
    /// Pacing, with `--rt-factor` only.
    pub realtime: Option<RealTime>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_come_within_a_thousandth_of_the_truth_and_survive_the_file_form() {
        let mut h = LatencyHistogram::default();
        for k in 1..=1000 {
            h.add(k as f64);
        }
        let s = h.stats();
        assert_eq!(s.count, 1000);
        assert!((s.mean_us - 500.5).abs() < 1e-9);
        for (q, truth) in [(s.p50_us, 500.0), (s.p90_us, 900.0), (s.p99_us, 990.0)] {
            assert!((q / truth - 1.0).abs() < 0.001, "{q} vs {truth}");
        }
        assert_eq!(s.max_us, 1000.0);
        let mut two = LatencyHistogram::default();
        two.merge(&h);
        two.merge(&h);
        assert_eq!(two.count, 2000);
        assert_eq!(two.quantile(0.5), h.quantile(0.5));
        assert_eq!(s.histogram.iter().map(|b| b.count).sum::<u64>(), 1000);
        let back: LatencyHistogram = serde_json::from_str(&serde_json::to_string(&h).unwrap()).unwrap();
        assert_eq!(back, h);
        assert_eq!(LatencyHistogram::of(&[3.0, 1.0, 2.0]).percentiles(), Some([2.0, 3.0, 3.0, 3.0]));
    }
}
