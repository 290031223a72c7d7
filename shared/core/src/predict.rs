//! The `predicted` cost function: an analytic estimate of the time each
//! policy needs to restore a failing rationale, from what the AUV knows when
//! it starts the policy (docs/LEARNING.md, "predicted").
//!
//! The estimate walks the policy's own program (`policy::program`) from the
//! AUV's position: every GOTO costs its distance over v; every listen but the
//! last times out (its full limit); the last listen links after c_w (the
//! partner is assumed to be there); a satellite session costs S and is
//! assumed to be answered with *go to P and connect* (distance to P over v,
//! then c_w). With R = 0 a policy that does not call the satellite can never
//! link, and costs infinity. It knows nothing of the partner or the ocean:
//! it is the baseline the learned costs must beat.

use crate::params::Params;
use crate::policy::{program, Op, PolicyInput, PolicyKind};
use glam::DVec2;

/// Predicted seconds for `kind` to restore the rationale, from `input`.
pub fn predicted_cost_s(kind: PolicyKind, input: &PolicyInput, params: &Params) -> f64 {
    if params.wifi_range <= 0.0 && !kind.calls_satellite() {
        // With R = 0 no link ever forms: a local policy cannot restore CANCONNECT.
        return f64::INFINITY;
    }
    // The program's shape does not depend on R-STAR-GOTO's draws, only its points do.
    let ops = program(kind, &PolicyInput { star_phase: 0.0, star_first: 0, ..*input }, params);
    let last_listen = ops.iter().rposition(|o| matches!(o, Op::Connect { .. }));
    let travel = |a: DVec2, b: DVec2| a.distance(b) / params.speed;
    let mut at = input.position;
    let mut t = 0.0;
    for (k, op) in ops.iter().enumerate() {
        match *op {
            Op::Goto(p) => {
                t += travel(at, p);
                at = p;
            }
            Op::Connect { limit_us, .. } if Some(k) == last_listen => {
                t += params.wifi_attempt_cost.min(limit_us as f64 / 1e6);
            }
            Op::Connect { limit_us, .. } => t += limit_us as f64 / 1e6,
            Op::Satellite => t += params.satellite_cost + travel(at, input.target) + params.wifi_attempt_cost,
            Op::HoldUntil(_) => {}
        }
    }
    t
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn predictions_follow_the_programs() {
        let p = Params::default();
        let input = PolicyInput {
            target: DVec2::new(8.0, 4.0),
            partner: crate::plan::Partners::one(2),
            position: DVec2::new(8.128, 4.0),
            star_phase: 0.7,
            star_first: 2,
            star_radius_km: p.wifi_range,
        };
        let leg = 0.128 / p.speed; // 100 s
        let close = |a: f64, b: f64| (a - b).abs() < 1e-9;
        assert!(close(predicted_cost_s(PolicyKind::Goto, &input, &p), leg + p.wifi_attempt_cost));
        assert!(close(
            predicted_cost_s(PolicyKind::Satellite, &input, &p),
            p.satellite_cost + leg + p.wifi_attempt_cost
        ));
        assert!(close(
            predicted_cost_s(PolicyKind::GotoSatellite, &input, &p),
            leg + p.satellite_cost + p.wifi_attempt_cost
        ));
        assert!(close(predicted_cost_s(PolicyKind::ConnectGoto, &input, &p), 2.0 * p.wifi_attempt_cost + leg));
        // The star: an attempt, five points on the circle of radius R with an
        // attempt each, then P and the final listen.
        let star = predicted_cost_s(PolicyKind::StarGoto, &input, &p);
        assert!(star > predicted_cost_s(PolicyKind::ConnectGoto, &input, &p) + 4.0 * p.wifi_attempt_cost);
    }
}
