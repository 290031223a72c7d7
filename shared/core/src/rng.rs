//! Random streams that do not depend on scheduling.
//!
//! Every draw comes from a stream keyed by (run seed, episode, entity, purpose,
//! counter), e.g. "the 3rd surfacing of AUV 2 in episode 17", so the numbers are
//! the same however processes interleave, on every transport.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// What a stream is for; part of its key.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u64)]
pub enum Purpose {
    /// The ocean current applied at a surfacing.
    Current = 1,
    /// R-STAR-GOTO's random phase and first point.
    Star = 2,
    /// Whether a satellite session is lost (fault plan).
    SatDrop = 3,
    /// Whether a wifi link is lost (fault plan).
    WifiDrop = 4,
}

/// SplitMix64 finaliser: a well-mixed 64-bit hash step.
fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The stream for one key.
pub fn stream(seed: u64, episode: u64, entity: u64, purpose: Purpose, counter: u64) -> ChaCha8Rng {
    let mut h = mix(seed);
    for part in [episode, entity, purpose as u64, counter] {
        h = mix(h ^ part);
    }
    ChaCha8Rng::seed_from_u64(h)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng;

    #[test]
    fn streams_are_reproducible_and_distinct() {
        let a: u64 = stream(1, 2, 3, Purpose::Current, 4).random();
        let b: u64 = stream(1, 2, 3, Purpose::Current, 4).random();
        assert_eq!(a, b);
        let keys = [(2, 2, 3, 4), (1, 3, 3, 4), (1, 2, 4, 4), (1, 2, 3, 5)];
        for (s, e, n, c) in keys {
            let other: u64 = stream(s, e, n, Purpose::Current, c).random();
            assert_ne!(a, other);
        }
        let star: u64 = stream(1, 2, 3, Purpose::Star, 4).random();
        assert_ne!(a, star);
    }
}
