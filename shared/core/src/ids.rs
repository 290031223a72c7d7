//! Who is who: federate roles and their dense numeric ids.
//!
//! Ids are dense so that per-federate tables are plain vectors and the clock's
//! wake-up set is a bitset (`fedset.rs`); the order (ocean, planner, wifi, satellite,
//! AUV 1..N) is also the tie-break order of deliveries within a microstep.

use iceoryx2_bb_derive_macros::ZeroCopySend;
use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// Dense federate index.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash, ZeroCopySend, Serialize, Deserialize)]
pub struct FedId(pub u16);

/// The kind of a federate (and of its OS process).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize)]
pub enum Role {
    /// The ocean: displaces a surfacing AUV by the current.
    Ocean,
    /// The central planner, reached over the satellite.
    Planner,
    /// The wifi channel between surfaced AUVs.
    Wifi,
    /// The satellite channel between AUVs and the planner.
    Satellite,
    /// AUV with its 1-based team id.
    Auv(u16),
}

impl Role {
    /// The four federates every team has, in id order (ids 0..4).
    pub const FIXED: [Role; 4] = [Role::Ocean, Role::Planner, Role::Wifi, Role::Satellite];

    /// The role's dense id.
    pub fn id(self) -> FedId {
        match self {
            Role::Ocean => FedId(0),
            Role::Planner => FedId(1),
            Role::Wifi => FedId(2),
            Role::Satellite => FedId(3),
            Role::Auv(i) => FedId(3 + i),
        }
    }

    /// The role of id `id`.
    pub fn of(id: FedId) -> Role {
        match id.0 {
            0 => Role::Ocean,
            1 => Role::Planner,
            2 => Role::Wifi,
            3 => Role::Satellite,
            n => Role::Auv(n - 3),
        }
    }

    /// Every federate of a team of `n_auvs`, in id order.
    pub fn all(n_auvs: usize) -> Vec<Role> {
        let mut v = Role::FIXED.to_vec();
        v.extend((1..=n_auvs as u16).map(Role::Auv));
        v
    }
}

impl FedId {
    /// The id of AUV `i` (1-based).
    pub fn auv(i: u16) -> FedId {
        Role::Auv(i).id()
    }
    /// The id as a table index.
    pub fn index(self) -> usize {
        self.0 as usize
    }
}

impl fmt::Display for Role {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Role::Ocean => write!(f, "ocean"),
            Role::Planner => write!(f, "planner"),
            Role::Wifi => write!(f, "wifi"),
            Role::Satellite => write!(f, "satellite"),
            Role::Auv(i) => write!(f, "auv:{i}"),
        }
    }
}

impl fmt::Display for FedId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        Role::of(*self).fmt(f)
    }
}

impl FromStr for Role {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "ocean" => Ok(Role::Ocean),
            "planner" => Ok(Role::Planner),
            "wifi" => Ok(Role::Wifi),
            "satellite" => Ok(Role::Satellite),
            _ => {
                let n = s.strip_prefix("auv:").and_then(|n| n.parse::<u16>().ok()).filter(|n| *n >= 1).ok_or_else(
                    || format!("unknown federate `{s}` (expected ocean, planner, wifi, satellite or auv:N)"),
                )?;
                Ok(Role::Auv(n))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn roles_round_trip_through_ids_and_names() {
        for r in Role::all(3) {
            assert_eq!(Role::of(r.id()), r);
            assert_eq!(r.to_string().parse::<Role>().unwrap(), r);
        }
        assert!("auv:0".parse::<Role>().is_err());
        assert!("boat".parse::<Role>().is_err());
    }
}
