//! The ocean current model (MODEL.md §4): one displacement per surfacing.

use crate::rng::{stream, Purpose};
use glam::DVec2;
use rand_distr::{Distribution, StandardNormal};
use serde::Serialize;
use std::collections::BTreeMap;

/// How the ocean displaces a surfacing AUV.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub enum CurrentModel {
    /// No current at all.
    None,
    /// Independent normals per axis: mean and standard deviation, km.
    Gaussian {
        /// Mean displacement (x, y), km.
        mean: DVec2,
        /// Standard deviation (x, y), km.
        sd: DVec2,
    },
    /// Exact displacements for tests: `(auv, k-th surfacing) -> (dx, dy)`;
    /// surfacings not listed get none.
    Scripted(BTreeMap<(u16, u32), DVec2>),
}

impl CurrentModel {
    /// The displacement of AUV `auv` at its `count`-th surfacing (1-based).
    pub fn displacement(&self, seed: u64, episode: u32, auv: u16, count: u32) -> DVec2 {
        match self {
            CurrentModel::None => DVec2::ZERO,
            CurrentModel::Scripted(map) => map.get(&(auv, count)).copied().unwrap_or(DVec2::ZERO),
            CurrentModel::Gaussian { mean, sd } => {
                let mut rng = stream(seed, episode as u64, auv as u64, Purpose::Current, count as u64);
                // Always draw both axes, so the y draw does not depend on whether x
                // has a spread; sd = 0 then gives exactly the mean.
                let axis = |m: f64, s: f64, rng: &mut rand_chacha::ChaCha8Rng| {
                    let z: f64 = StandardNormal.sample(rng);
                    if s == 0.0 {
                        m
                    } else {
                        m + s * z
                    }
                };
                let dx = axis(mean.x, sd.x, &mut rng);
                let dy = axis(mean.y, sd.y, &mut rng);
                DVec2::new(dx, dy)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zero_spread_is_exactly_the_mean() {
        let m = CurrentModel::Gaussian { mean: DVec2::new(1.0, 0.0), sd: DVec2::ZERO };
        assert_eq!(m.displacement(7, 0, 1, 1), DVec2::new(1.0, 0.0));
    }

    #[test]
    fn gaussian_samples_have_the_configured_moments() {
        let m = CurrentModel::Gaussian { mean: DVec2::new(1.0, -0.5), sd: DVec2::new(0.02, 0.3) };
        let n = 20_000;
        let xs: Vec<DVec2> = (0..n).map(|k| m.displacement(3, k, 1, 1)).collect();
        let mean = xs.iter().copied().sum::<DVec2>() / n as f64;
        let var = xs.iter().map(|d| (*d - mean) * (*d - mean)).sum::<DVec2>() / n as f64;
        assert!((mean.x - 1.0).abs() < 0.001 && (mean.y + 0.5).abs() < 0.01, "{mean}");
        assert!((var.x.sqrt() - 0.02).abs() < 0.001 && (var.y.sqrt() - 0.3).abs() < 0.01, "{var}");
    }

    #[test]
    fn scripted_displacements_apply_to_their_surfacing_only() {
        let mut map = BTreeMap::new();
        map.insert((2, 1), DVec2::new(0.128, 0.0));
        let m = CurrentModel::Scripted(map);
        assert_eq!(m.displacement(0, 0, 2, 1), DVec2::new(0.128, 0.0));
        assert_eq!(m.displacement(0, 0, 2, 2), DVec2::ZERO);
        assert_eq!(m.displacement(0, 0, 1, 1), DVec2::ZERO);
    }
}
