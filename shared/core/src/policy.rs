//! The five replan policies (MODEL.md §6) as data, and the programs they run.
//!
//! A policy expands, when it starts, into a short program of primitive
//! operations; the AUV federate runs programs. That keeps every policy a plain
//! state machine ("simple state-machines", paper IV-D) without a type per policy.

use crate::params::Params;
use crate::plan::{Partners, RationaleKind};
use crate::time::Micros;
use glam::DVec2;
use serde::{Deserialize, Serialize};
use std::f64::consts::TAU;

/// The paper's replan policies.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub enum PolicyKind {
    /// SATELLITE; the planner's reply takes over.
    #[serde(rename = "R-SATELLITE")]
    Satellite,
    /// GOTO P; SATELLITE; the reply takes over.
    #[serde(rename = "R-GOTO-SATELLITE")]
    GotoSatellite,
    /// GOTO P; CONNECT j (limit W).
    #[serde(rename = "R-GOTO")]
    Goto,
    /// CONNECT j (one attempt); if no link, as R-GOTO.
    #[serde(rename = "R-CONNECT-GOTO")]
    ConnectGoto,
    /// Attempt CONNECT j, then at each of five points on a circle around the AUV; if no link, as R-GOTO.
    #[serde(rename = "R-STAR-GOTO")]
    StarGoto,
}

impl PolicyKind {
    /// Every policy, in the paper's order (the index of [`PolicyKind::index`]).
    pub const ALL: [PolicyKind; 5] = [
        PolicyKind::Satellite,
        PolicyKind::GotoSatellite,
        PolicyKind::Goto,
        PolicyKind::ConnectGoto,
        PolicyKind::StarGoto,
    ];

    /// The paper's name: `R-SATELLITE`, `R-GOTO` ….
    pub fn name(self) -> &'static str {
        match self {
            PolicyKind::Satellite => "R-SATELLITE",
            PolicyKind::GotoSatellite => "R-GOTO-SATELLITE",
            PolicyKind::Goto => "R-GOTO",
            PolicyKind::ConnectGoto => "R-CONNECT-GOTO",
            PolicyKind::StarGoto => "R-STAR-GOTO",
        }
    }

    /// The policy named `s` (any case).
    pub(crate) fn parse(s: &str) -> Option<PolicyKind> {
        PolicyKind::ALL.into_iter().find(|p| p.name().eq_ignore_ascii_case(s))
    }

    /// Dense index, for per-policy counters.
    pub fn index(self) -> usize {
        PolicyKind::ALL.iter().position(|p| *p == self).expect("listed")
    }

    /// Whether the policy hands over to the central planner.
    pub fn calls_satellite(self) -> bool {
        matches!(self, PolicyKind::Satellite | PolicyKind::GotoSatellite)
    }

    /// The default β: satellite policies restore anything, the others CANCONNECT.
    pub fn default_beta(self) -> Vec<RationaleKind> {
        if self.calls_satellite() {
            RationaleKind::ALL.to_vec()
        } else {
            vec![RationaleKind::CanConnect]
        }
    }
}

/// One entry of the scenario's policy table.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PolicySpec {
    /// The policy.
    pub kind: PolicyKind,
    /// The rationale kinds it can restore (its β).
    pub beta: Vec<RationaleKind>,
}

/// One primitive operation of a running program.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub enum Op {
    /// Travel on the surface to a point.
    Goto(DVec2),
    /// Listen for `partner` for at most `limit_us`.
    Connect {
        /// The partners to link with.
        partner: Partners,
        /// The longest the listen lasts, µs.
        limit_us: Micros,
    },
    /// One satellite session with the planner.
    Satellite,
    /// Stay surfaced and stopped until the given time (planner's *proceed at*).
    HoldUntil(Micros),
}

/// What a policy knows when it starts (its α).
#[derive(Clone, Copy, Debug)]
pub struct PolicyInput {
    /// The location the failing rationale wants (P).
    pub target: DVec2,
    /// The partners of a CANCONNECT (none for AT/NEAR).
    pub partner: Partners,
    /// Where the AUV is now.
    pub position: DVec2,
    /// For R-STAR-GOTO: a uniform phase in [0, 1) and a uniform first point in 0..5.
    pub star_phase: f64,
    /// The index of the first point of the circle to visit, 0..5.
    pub star_first: usize,
    /// Radius of R-STAR-GOTO's circle, km: the wifi range R unless
    /// `readings.star_radius_km` says otherwise ([`Scenario::star_radius_km`]).
    ///
    /// [`Scenario::star_radius_km`]: crate::scenario::Scenario::star_radius_km
    pub star_radius_km: f64,
}

/// Number of points of R-STAR-GOTO's circle.
pub const STAR_POINTS: usize = 5;

/// The program a policy runs, given its input.
pub fn program(kind: PolicyKind, input: &PolicyInput, params: &Params) -> Vec<Op> {
    let attempt = Op::Connect { partner: input.partner, limit_us: params.cw_us() };
    let wait = Op::Connect { partner: input.partner, limit_us: params.w_us() };
    let goto_p = Op::Goto(input.target);
    match kind {
        PolicyKind::Satellite => vec![Op::Satellite],
        PolicyKind::GotoSatellite => vec![goto_p, Op::Satellite],
        PolicyKind::Goto => vec![goto_p, wait],
        PolicyKind::ConnectGoto => vec![attempt, goto_p, wait],
        PolicyKind::StarGoto => {
            let mut ops = vec![attempt];
            for p in star_points(input.position, input.star_radius_km, input.star_phase, input.star_first) {
                ops.push(Op::Goto(p));
                ops.push(attempt);
            }
            ops.push(goto_p);
            ops.push(wait);
            ops
        }
    }
}

/// R-STAR-GOTO's visiting order: five points evenly spaced on a circle of radius
/// `r` around `center` at phase `phase` (fraction of a turn); the first is
/// `first`, then always the unvisited point farthest from the current one
/// (ties: lowest index).
pub fn star_points(center: DVec2, r: f64, phase: f64, first: usize) -> Vec<DVec2> {
    let pts: Vec<DVec2> = (0..STAR_POINTS)
        .map(|k| {
            let a = TAU * (phase + k as f64 / STAR_POINTS as f64);
            center + r * DVec2::new(a.cos(), a.sin())
        })
        .collect();
    let mut visited = [false; STAR_POINTS];
    let mut order = Vec::with_capacity(STAR_POINTS);
    let mut cur = first % STAR_POINTS;
    loop {
        visited[cur] = true;
        order.push(pts[cur]);
        let here = pts[cur];
        let next = (0..STAR_POINTS).filter(|k| !visited[*k]).fold(None, |best: Option<usize>, k| match best {
            Some(b) if pts[b].distance(here) >= pts[k].distance(here) => Some(b),
            _ => Some(k),
        });
        match next {
            Some(n) => cur = n,
            None => break,
        }
    }
    order
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn star_visits_five_points_on_the_circle_farthest_first() {
        let c = DVec2::new(2.0, 3.0);
        let pts = star_points(c, 0.1, 0.0, 0);
        assert_eq!(pts.len(), 5);
        for p in &pts {
            assert!((p.distance(c) - 0.1).abs() < 1e-12);
        }
        // From point 0 the farthest are 2 and 3 (equal): lowest index, 2; then from 2
        // the farthest unvisited is 4 (2 and 0 are neighbours-of-opposite); pentagram order.
        let all: Vec<DVec2> = (0..5)
            .map(|k| {
                let a = TAU * k as f64 / 5.0;
                c + 0.1 * DVec2::new(a.cos(), a.sin())
            })
            .collect();
        let idx: Vec<usize> = pts.iter().map(|p| all.iter().position(|q| q.distance(*p) < 1e-12).unwrap()).collect();
        assert_eq!(idx, vec![0, 2, 4, 1, 3]);
        // Every hop is a long diagonal of the pentagon: 2 r sin(72°).
        let diagonal = 2.0 * 0.1 * (TAU / 5.0).sin();
        for w in pts.windows(2) {
            assert!((w[0].distance(w[1]) - diagonal).abs() < 1e-12);
        }
    }

    #[test]
    fn policy_programs_follow_the_table() {
        let params = Params::default();
        let input = PolicyInput {
            target: DVec2::new(8.0, 4.0),
            partner: Partners::one(2),
            position: DVec2::new(8.3, 4.0),
            star_phase: 0.25,
            star_first: 3,
            star_radius_km: params.wifi_range,
        };
        assert_eq!(program(PolicyKind::Satellite, &input, &params), vec![Op::Satellite]);
        assert_eq!(program(PolicyKind::GotoSatellite, &input, &params), vec![Op::Goto(input.target), Op::Satellite]);
        let w = Op::Connect { partner: Partners::one(2), limit_us: 300_000_000 };
        let a = Op::Connect { partner: Partners::one(2), limit_us: 3_000_000 };
        assert_eq!(program(PolicyKind::Goto, &input, &params), vec![Op::Goto(input.target), w]);
        assert_eq!(program(PolicyKind::ConnectGoto, &input, &params), vec![a, Op::Goto(input.target), w]);
        let star = program(PolicyKind::StarGoto, &input, &params);
        assert_eq!(star.len(), 1 + 2 * 5 + 2);
        assert_eq!(star[0], a);
        assert_eq!(star[11], Op::Goto(input.target));
        assert_eq!(star[12], w);
    }
}
