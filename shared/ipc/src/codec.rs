//! Between the wire contract ([`crate::wire`]) and the model's own types.
//! Encoding is total. Decoding validates everything a federate written
//! elsewhere could get wrong (tags, ids, flags, non-finite numbers, times out
//! of range) and names the field, so a bad sample ends the run with a
//! message instead of a panic or a silently wrong result. Round trips are
//! exact: the co-sim moves the same values the in-process engine moves.

use crate::wire::*;
use auvsim_core::clock::{FedSet, GrantEntry, GrantKind, Report};
use auvsim_core::fedset::Bits;
use auvsim_core::ids::{FedId, Role};
use auvsim_core::msg::{Body, Envelope, Failing, MissionLog, Order, Pos, Uplink};
use auvsim_core::plan::{Partners, RationaleKind};
use auvsim_core::time::{Instant, Micros, MAX_SIM_US, NEVER};

/// What is wrong with a sample: the field and why.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("field `{field}` {why}")]
pub struct WireError {
    /// The field's name in the wire struct.
    pub field: &'static str,
    /// What is wrong with its value.
    pub why: String,
}

fn bad(field: &'static str, why: impl Into<String>) -> WireError {
    WireError { field, why: why.into() }
}

fn pos(p: Pos) -> WirePos {
    WirePos { x: p.x, y: p.y }
}

fn finite_pos(field: &'static str, p: WirePos) -> Result<Pos, WireError> {
    if p.x.is_finite() && p.y.is_finite() {
        Ok(Pos { x: p.x, y: p.y })
    } else {
        Err(bad(field, format!("= ({}, {}) is not a finite position", p.x, p.y)))
    }
}

fn finite(field: &'static str, v: f64) -> Result<f64, WireError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(bad(field, format!("= {v} is not finite")))
    }
}

/// A time: in `0..=MAX_SIM_US`, or [`NEVER`].
fn time(field: &'static str, us: i64) -> Result<Micros, WireError> {
    if (0..=MAX_SIM_US).contains(&us) || us == NEVER {
        Ok(us)
    } else {
        Err(bad(field, format!("= {us} µs is outside 0..=2^53 (and not NEVER = i64::MAX)")))
    }
}

fn instant(field: &'static str, us: i64, micro: u32) -> Result<Instant, WireError> {
    Ok(Instant { us: time(field, us)?, micro })
}

fn rationale_tag(k: RationaleKind) -> u32 {
    match k {
        RationaleKind::At => rationale_tag::AT,
        RationaleKind::Near => rationale_tag::NEAR,
        RationaleKind::CanConnect => rationale_tag::CANCONNECT,
    }
}

// ---- grants and reports -------------------------------------------------

/// A grant entry's wire form.
pub fn encode_entry(e: &GrantEntry) -> WireGrantEntry {
    let (kind, cell, episode) = match e.kind {
        GrantKind::Begin { cell, episode } => (grant_kind::BEGIN, cell, episode),
        GrantKind::Advance => (grant_kind::ADVANCE, 0, 0),
        GrantKind::Rejoin { cell, episode } => (grant_kind::REJOIN, cell, episode),
        GrantKind::End => (grant_kind::END, 0, 0),
        GrantKind::Abandon => (grant_kind::ABANDON, 0, 0),
    };
    WireGrantEntry {
        at_us: e.at.us,
        at_micro: e.at.micro,
        slot: e.slot,
        kind,
        cell,
        episode,
        until_us: e.until.us,
        until_micro: e.until.micro,
        flags: if e.hand_over { crate::wire::entry_flags::MAY_HAND_OVER } else { 0 },
    }
}

/// Decodes and checks a grant entry (kind, flags, instants).
pub fn decode_entry(w: &WireGrantEntry) -> Result<GrantEntry, WireError> {
    let kind = match w.kind {
        grant_kind::BEGIN => GrantKind::Begin { cell: w.cell, episode: w.episode },
        grant_kind::ADVANCE => GrantKind::Advance,
        grant_kind::REJOIN => GrantKind::Rejoin { cell: w.cell, episode: w.episode },
        grant_kind::END => GrantKind::End,
        grant_kind::ABANDON => GrantKind::Abandon,
        k => return Err(bad("kind", format!("= {k} is not a grant kind (1..=5)"))),
    };
    let at = instant("at_us", w.at_us, w.at_micro)?;
    let until = Instant::new(w.until_us, w.until_micro);
    if until <= at {
        return Err(bad("until_us", format!("= {until} is not after the granted instant {at}")));
    }
    use crate::wire::entry_flags;
    if w.flags & !entry_flags::ALL != 0 {
        return Err(bad("flags", format!("= {:#x} has unknown bits (known: {:#x})", w.flags, entry_flags::ALL)));
    }
    let hand_over = w.flags & entry_flags::MAY_HAND_OVER != 0;
    Ok(GrantEntry { slot: w.slot, at, kind, until, hand_over })
}

/// A report's wire form.
pub fn encode_report(r: &Report) -> WireReport {
    let flags = (r.has_next as u16 * report_flags::HAS_NEXT)
        | (r.restart as u16 * report_flags::RESTART)
        | (r.finished as u16 * report_flags::FINISHED)
        | (r.handed_off as u16 * report_flags::HANDED_OFF);
    let next = if r.has_next { r.next } else { Instant::ZERO };
    WireReport {
        next_us: next.us,
        next_micro: next.micro,
        slot: r.slot,
        flags,
        sent_to: r.sent_to.bits().words(),
        at_us: r.at.us,
        at_micro: r.at.micro,
        pad0: 0,
    }
}

/// Decodes a report and checks it against the round (its slot was granted
/// at `window.0`, with the chain bound `window.1`) and the team (`team`:
/// its federates).
pub fn decode_report(w: &WireReport, window: (Instant, Instant), team: FedSet) -> Result<Report, WireError> {
    let at = Instant::new(w.at_us, w.at_micro);
    if at < window.0 || at >= window.1 {
        return Err(bad(
            "at_us",
            format!(
                "= {at} is outside what the round allowed for the slot ({} up to, not including, {})",
                window.0, window.1
            ),
        ));
    }
    if w.flags & !report_flags::ALL != 0 {
        return Err(bad("flags", format!("= {:#x} has unknown bits (known: {:#x})", w.flags, report_flags::ALL)));
    }
    let sent_to = FedSet::from_bits(Bits::from_words(w.sent_to));
    let outside = sent_to.minus(team);
    if !outside.is_empty() {
        let ids: Vec<String> = outside.iter().map(|f| f.0.to_string()).collect();
        return Err(bad(
            "sent_to",
            format!("names federates outside the team (ids 0..{}): {}", team.len(), ids.join(", ")),
        ));
    }
    let has_next = w.flags & report_flags::HAS_NEXT != 0;
    let next = if has_next { instant("next_us", w.next_us, w.next_micro)? } else { Instant::ZERO };
    if has_next && next <= at {
        return Err(bad("next_us", format!("= {next} is not after the granted instant {at} (a time in the past)")));
    }
    let handed_off = w.flags & report_flags::HANDED_OFF != 0;
    if handed_off && sent_to.is_empty() {
        return Err(bad("flags", "say HANDED_OFF, but `sent_to` names nobody to hand over to".to_string()));
    }
    Ok(Report {
        slot: w.slot,
        has_next,
        next,
        at,
        sent_to,
        handed_off,
        handoff_until: Instant::ZERO,
        restart: w.flags & report_flags::RESTART != 0,
        finished: w.flags & report_flags::FINISHED != 0,
    })
}

// ---- messages -----------------------------------------------------------

fn put_uplink(w: &mut WireEnvelope, u: &Uplink) {
    w.uplink_auv = u.auv;
    w.flags = (u.rejoin as u32 * uplink_flags::REJOIN) | (u.has_failure as u32 * uplink_flags::HAS_FAILURE);
    w.uplink_pos = pos(u.position);
    w.failing_kind = rationale_tag(u.failing.kind);
    w.failing_target = pos(u.failing.target);
    w.failing_partner = u.failing.partner.bits.words();
    w.failing_rendezvous = u.failing.rendezvous;
}

fn get_uplink(w: &WireEnvelope, n_auvs: u16) -> Result<Uplink, WireError> {
    if w.flags & !uplink_flags::ALL != 0 {
        return Err(bad("flags", format!("= {:#x} has unknown bits (known: {:#x})", w.flags, uplink_flags::ALL)));
    }
    let has_failure = w.flags & uplink_flags::HAS_FAILURE != 0;
    let kind = match w.failing_kind {
        rationale_tag::AT => RationaleKind::At,
        rationale_tag::NEAR => RationaleKind::Near,
        rationale_tag::CANCONNECT => RationaleKind::CanConnect,
        0 if !has_failure => RationaleKind::At,
        k => return Err(bad("failing_kind", format!("= {k} is not a rationale (1 AT, 2 NEAR, 3 CANCONNECT)"))),
    };
    Ok(Uplink {
        auv: auv_id("uplink_auv", w.uplink_auv, n_auvs)?,
        rejoin: w.flags & uplink_flags::REJOIN != 0,
        position: finite_pos("uplink_pos", w.uplink_pos)?,
        has_failure,
        failing: Failing {
            kind,
            target: finite_pos("failing_target", w.failing_target)?,
            partner: partners("failing_partner", w.failing_partner, n_auvs)?,
            rendezvous: w.failing_rendezvous,
        },
    })
}

fn put_log(w: &mut WireEnvelope, l: &MissionLog) {
    w.log_step = l.step;
    w.log_pos = pos(l.position);
    w.log_surfacings = l.surfacings;
    w.log_star_draws = l.star_draws;
    w.log_replans = l.replans;
    w.log_policy_runs = l.policy_runs;
    w.log_surfaced_km = l.surfaced_km;
    w.log_submerged_km = l.submerged_km;
}

fn get_log(w: &WireEnvelope) -> Result<MissionLog, WireError> {
    Ok(MissionLog {
        step: w.log_step,
        position: finite_pos("log_pos", w.log_pos)?,
        surfacings: w.log_surfacings,
        star_draws: w.log_star_draws,
        replans: w.log_replans,
        policy_runs: w.log_policy_runs,
        surfaced_km: finite("log_surfaced_km", w.log_surfaced_km)?,
        submerged_km: finite("log_submerged_km", w.log_submerged_km)?,
    })
}

fn auv_id(field: &'static str, auv: u16, n_auvs: u16) -> Result<u16, WireError> {
    if (1..=n_auvs).contains(&auv) {
        Ok(auv)
    } else {
        Err(bad(field, format!("= {auv} is not an AUV of this team (1..={n_auvs})")))
    }
}

fn partners(field: &'static str, words: WireSet, n_auvs: u16) -> Result<Partners, WireError> {
    // Id k is AUV k: ids 1..=n_auvs.
    let bits = Bits::from_words(words);
    let team = Bits::below(n_auvs as usize + 1).minus(Bits::one(0));
    let outside = bits.minus(team);
    if !outside.is_empty() {
        let ids: Vec<String> = outside.iter().map(|a| a.to_string()).collect();
        return Err(bad(field, format!("names AUVs outside the team (1..={n_auvs}): {}", ids.join(", "))));
    }
    Ok(Partners { bits })
}

/// A message's wire form.
pub fn encode(m: &Envelope) -> WireEnvelope {
    let mut w = WireEnvelope {
        sent_us: m.sent.us,
        sent_micro: m.sent.micro,
        seq: m.seq,
        episode: m.episode,
        slot: m.slot,
        from: m.from.0,
        to: m.to.0,
        ..Default::default()
    };
    match m.body {
        Body::Surfacing { target, count, from, dive_us } => {
            w.body = body_tag::SURFACING;
            w.pos = pos(target);
            w.count = count;
            w.dive_from = pos(from);
            w.dive_us = dive_us;
        }
        Body::Surfaced { position } => {
            w.body = body_tag::SURFACED;
            w.pos = pos(position);
        }
        Body::Listen { partner, position, until_us } => {
            w.body = body_tag::LISTEN;
            w.partner = partner.bits.words();
            w.pos = pos(position);
            w.time_us = until_us;
        }
        Body::Linked { partner, complete_us } => {
            w.body = body_tag::LINKED;
            w.partner = partner.bits.words();
            w.time_us = complete_us;
        }
        Body::ListenExpired { partner } => {
            w.body = body_tag::LISTEN_EXPIRED;
            w.partner = partner.bits.words();
        }
        Body::SatRequest { uplink } => {
            w.body = body_tag::SAT_REQUEST;
            put_uplink(&mut w, &uplink);
        }
        Body::Uplinked { uplink, session_end_us } => {
            w.body = body_tag::UPLINKED;
            put_uplink(&mut w, &uplink);
            w.time_us = session_end_us;
        }
        Body::SessionEnd { auv } => {
            w.body = body_tag::SESSION_END;
            w.auv = auv;
        }
        Body::Reply { auv, order } => {
            w.body = body_tag::REPLY;
            w.auv = auv;
            match order {
                Order::Connect { partner, limit_us } => {
                    w.order = order_tag::CONNECT;
                    w.partner = partner.bits.words();
                    w.time_us = limit_us;
                }
                Order::GotoConnect { target, partner, limit_us } => {
                    w.order = order_tag::GOTO_CONNECT;
                    w.pos = pos(target);
                    w.partner = partner.bits.words();
                    w.time_us = limit_us;
                }
                Order::ProceedAt { t_rel_us } => {
                    w.order = order_tag::PROCEED_AT;
                    w.time_us = t_rel_us;
                }
                Order::GotoGoOn { target } => {
                    w.order = order_tag::GOTO_GO_ON;
                    w.pos = pos(target);
                }
                Order::Failed => w.order = order_tag::FAILED,
                Order::Resume { log } => {
                    w.order = order_tag::RESUME;
                    put_log(&mut w, &log);
                }
                Order::CallAgain => w.order = order_tag::CALL_AGAIN,
            }
        }
        Body::Crashed { log } => {
            w.body = body_tag::CRASHED;
            put_log(&mut w, &log);
        }
    }
    w
}

/// Whether the protocol lets `from` send `body` to `to` (docs/PROTOCOL.md
/// §4): each kind of message has its senders and receivers, so a federate
/// that sends what only another may send is refused, not believed.
pub fn may_send(from: Role, to: Role, body: &Body) -> bool {
    use Role::*;
    match body {
        Body::Surfacing { .. } => matches!((from, to), (Auv(_), Ocean)),
        Body::Surfaced { .. } => matches!((from, to), (Ocean, Auv(_))),
        Body::Listen { .. } => matches!((from, to), (Auv(_), Wifi)),
        Body::Linked { .. } | Body::ListenExpired { .. } => matches!((from, to), (Wifi, Auv(_))),
        Body::SatRequest { .. } => matches!((from, to), (Auv(_), Satellite)),
        Body::Uplinked { .. } | Body::SessionEnd { .. } => matches!((from, to), (Satellite, Planner)),
        Body::Reply { .. } => matches!((from, to), (Planner, Satellite) | (Satellite, Auv(_))),
        Body::Crashed { .. } => matches!(
            (from, to),
            (Auv(_), Planner | Wifi | Satellite) | (Ocean | Wifi | Satellite, Auv(_)) | (Planner, Satellite)
        ),
    }
}

/// Every federate `from` may send some message to ([`may_send`]), in a
/// team of `n_auvs`.
pub fn receivers(from: Role, n_auvs: u16) -> Vec<Role> {
    use Role::*;
    let auvs = (1..=n_auvs).map(Auv);
    match from {
        Auv(_) => vec![Ocean, Planner, Wifi, Satellite],
        Ocean | Wifi => auvs.collect(),
        Satellite => std::iter::once(Planner).chain(auvs).collect(),
        Planner => vec![Satellite],
    }
}

/// Who may send a kind of message, for the refusal.
fn senders(body: &Body) -> &'static str {
    match body {
        Body::Surfacing { .. } => "only an AUV sends it, to the ocean",
        Body::Surfaced { .. } => "only the ocean sends it, to an AUV",
        Body::Listen { .. } => "only an AUV sends it, to wifi",
        Body::Linked { .. } | Body::ListenExpired { .. } => "only wifi sends it, to an AUV",
        Body::SatRequest { .. } => "only an AUV sends it, to the satellite",
        Body::Uplinked { .. } | Body::SessionEnd { .. } => "only the satellite sends it, to the planner",
        Body::Reply { .. } => "only the planner sends it to the satellite, and the satellite to an AUV",
        Body::Crashed { .. } => {
            "an AUV sends it to the planner and the gates, a restarted gate or ocean to an AUV, a restarted \
             planner to the satellite"
        }
    }
}

/// The most messages one sender may put in one sample for one episode
/// slot, in a team of `n_auvs` AUVs (docs/PROTOCOL.md §4). A federate
/// handles one entry per slot per round, and answers at most a few messages
/// per AUV for it; the bound leaves room to spare and stops a flood before
/// it is decoded.
pub fn max_per_slot(n_auvs: u16) -> usize {
    4 * (4 + n_auvs as usize)
}

/// Decodes a message received by `me` in a team of `n_auvs` AUVs.
pub fn decode(w: &WireEnvelope, me: FedId, n_auvs: u16) -> Result<Envelope, WireError> {
    let n_feds = 4 + n_auvs;
    if w.from >= n_feds {
        return Err(bad("from", format!("= {} is not a federate of this team (0..{n_feds})", w.from)));
    }
    if w.to != me.0 {
        return Err(bad("to", format!("= {} but the message arrived at {me} ({})", w.to, me.0)));
    }
    let pts = |bits| partners("partner", bits, n_auvs);
    let body = match w.body {
        body_tag::SURFACING => Body::Surfacing {
            target: finite_pos("pos", w.pos)?,
            count: w.count,
            from: finite_pos("dive_from", w.dive_from)?,
            dive_us: time("dive_us", w.dive_us)?,
        },
        body_tag::SURFACED => Body::Surfaced { position: finite_pos("pos", w.pos)? },
        body_tag::LISTEN => Body::Listen {
            partner: pts(w.partner)?,
            position: finite_pos("pos", w.pos)?,
            until_us: time("time_us", w.time_us)?,
        },
        body_tag::LINKED => Body::Linked { partner: pts(w.partner)?, complete_us: time("time_us", w.time_us)? },
        body_tag::LISTEN_EXPIRED => Body::ListenExpired { partner: pts(w.partner)? },
        body_tag::SAT_REQUEST => Body::SatRequest { uplink: get_uplink(w, n_auvs)? },
        body_tag::UPLINKED => {
            Body::Uplinked { uplink: get_uplink(w, n_auvs)?, session_end_us: time("time_us", w.time_us)? }
        }
        body_tag::SESSION_END => Body::SessionEnd { auv: auv_id("auv", w.auv, n_auvs)? },
        body_tag::REPLY => {
            let order = match w.order {
                order_tag::CONNECT => {
                    Order::Connect { partner: pts(w.partner)?, limit_us: time("time_us", w.time_us)? }
                }
                order_tag::GOTO_CONNECT => Order::GotoConnect {
                    target: finite_pos("pos", w.pos)?,
                    partner: pts(w.partner)?,
                    limit_us: time("time_us", w.time_us)?,
                },
                order_tag::PROCEED_AT => Order::ProceedAt { t_rel_us: time("time_us", w.time_us)? },
                order_tag::GOTO_GO_ON => Order::GotoGoOn { target: finite_pos("pos", w.pos)? },
                order_tag::FAILED => Order::Failed,
                order_tag::RESUME => Order::Resume { log: get_log(w)? },
                order_tag::CALL_AGAIN => Order::CallAgain,
                k => return Err(bad("order", format!("= {k} is not an order (1..=7)"))),
            };
            Body::Reply { auv: auv_id("auv", w.auv, n_auvs)?, order }
        }
        body_tag::CRASHED => Body::Crashed { log: get_log(w)? },
        k => return Err(bad("body", format!("= {k} is not a message kind (1..=10)"))),
    };
    let (from, to) = (Role::of(FedId(w.from)), Role::of(me));
    if !may_send(from, to, &body) {
        let why = senders(&body);
        return Err(bad("body", format!("= {} ({}) may not come from {from} to {to}: {why}", w.body, body.name())));
    }
    match (body, from, to) {
        (Body::Reply { auv, .. }, Role::Satellite, Role::Auv(me)) if auv != me => {
            return Err(bad("auv", format!("= {auv} but the reply reached auv:{me}")));
        }
        (Body::SatRequest { uplink }, Role::Auv(a), _) if uplink.auv != a => {
            return Err(bad("uplink_auv", format!("= {} but the request came from auv:{a}", uplink.auv)));
        }
        _ => {}
    }
    Ok(Envelope {
        slot: w.slot,
        episode: w.episode,
        from: FedId(w.from),
        to: me,
        sent: instant("sent_us", w.sent_us, w.sent_micro)?,
        seq: w.seq,
        body,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn env(body: Body, from: u16, to: u16) -> Envelope {
        Envelope { slot: 3, episode: 77, from: FedId(from), to: FedId(to), sent: Instant::new(12_345, 2), seq: 9, body }
    }

    fn log() -> MissionLog {
        MissionLog {
            step: 4,
            position: Pos { x: 0.25, y: -1.5 },
            surfacings: 3,
            star_draws: 2,
            replans: 1,
            policy_runs: [1, 0, 2, 0, 5],
            surfaced_km: 0.125,
            submerged_km: 3.5,
        }
    }

    fn every_message() -> Vec<Envelope> {
        let p = Pos { x: 1.5, y: -0.25 };
        let two = Partners::of([1, 2]);
        let up = Uplink {
            auv: 2,
            rejoin: true,
            position: p,
            has_failure: true,
            failing: Failing { kind: RationaleKind::CanConnect, target: p, partner: Partners::one(1), rendezvous: 4 },
        };
        let mut v = vec![
            env(Body::Surfacing { target: p, count: 2, from: Pos { x: 0.0, y: 0.5 }, dive_us: 1_000_000 }, 4, 0),
            env(Body::Surfaced { position: p }, 0, 4),
            env(Body::Listen { partner: two, position: p, until_us: 99 }, 5, 2),
            env(Body::Linked { partner: two, complete_us: 100 }, 2, 5),
            env(Body::ListenExpired { partner: two }, 2, 5),
            env(Body::SatRequest { uplink: up }, 5, 3),
            env(Body::Uplinked { uplink: up, session_end_us: NEVER }, 3, 1),
            env(Body::SessionEnd { auv: 2 }, 3, 1),
            env(Body::Crashed { log: log() }, 4, 1),
        ];
        for order in [
            Order::Connect { partner: two, limit_us: 5 },
            Order::GotoConnect { target: p, partner: two, limit_us: 6 },
            Order::ProceedAt { t_rel_us: 7 },
            Order::GotoGoOn { target: p },
            Order::Failed,
            Order::Resume { log: log() },
            Order::CallAgain,
        ] {
            v.push(env(Body::Reply { auv: 1, order }, 3, 4));
        }
        v
    }

    #[test]
    fn every_message_round_trips_exactly() {
        for m in every_message() {
            assert_eq!(decode(&encode(&m), m.to, 2), Ok(m), "{m:?}");
        }
    }

    #[test]
    fn malformed_messages_are_refused_naming_the_field() {
        let good = encode(&every_message()[0]);
        type Spoil = Box<dyn Fn(&mut WireEnvelope)>;
        let cases: Vec<(&str, Spoil)> = vec![
            ("body", Box::new(|w| w.body = 99)),
            ("from", Box::new(|w| w.from = 40)),
            ("to", Box::new(|w| w.to = 1)),
            ("pos", Box::new(|w| w.pos.x = f64::NAN)),
            ("sent_us", Box::new(|w| w.sent_us = -5)),
            ("dive_us", Box::new(|w| w.dive_us = i64::MIN)),
        ];
        for (field, spoil) in cases {
            let mut w = good;
            spoil(&mut w);
            let e = decode(&w, FedId(0), 2).unwrap_err();
            assert_eq!(e.field, field, "{e}");
        }
        let mut w = encode(&every_message()[9]);
        w.auv = 2;
        assert_eq!(decode(&w, FedId(4), 2).unwrap_err().field, "auv");
        w = encode(&every_message()[5]);
        w.uplink_auv = 1;
        assert_eq!(decode(&w, FedId(3), 2).unwrap_err().field, "uplink_auv");
        w = encode(&every_message()[9]);
        w.order = 0;
        assert_eq!(decode(&w, FedId(4), 2).unwrap_err().field, "order");
        w = encode(&every_message()[2]);
        w.partner = Bits::one(9).words();
        assert_eq!(decode(&w, FedId(2), 2).unwrap_err().field, "partner");
    }

    /// Only the roles the protocol names may send a kind of message to a
    /// receiver: the ocean cannot send LINKED, nor an AUV a REPLY.
    #[test]
    fn a_body_from_a_role_that_may_not_send_it_is_refused() {
        for m in every_message() {
            for from in 0..6u16 {
                let mut w = encode(&m);
                w.from = from;
                let ok = may_send(Role::of(FedId(from)), Role::of(m.to), &m.body);
                let field = decode(&w, m.to, 2).err().map(|e| e.field);
                match (ok, field) {
                    (true, None) | (true, Some("auv" | "uplink_auv")) => {}
                    (false, Some("body")) => {}
                    other => panic!("{} from {from} to {}: {other:?}", m.body.name(), m.to),
                }
            }
        }
        let linked = Body::Linked { partner: Partners::one(2), complete_us: 5 };
        let mut w = encode(&env(linked, 0, 4));
        let e = decode(&w, FedId(4), 2).unwrap_err();
        assert!(e.field == "body" && e.why.contains("only wifi"), "{e}");
        w.from = 2;
        assert!(decode(&w, FedId(4), 2).is_ok());
    }

    #[test]
    fn entries_and_reports_round_trip_and_reports_are_checked() {
        for kind in [
            GrantKind::Begin { cell: 1, episode: 2 },
            GrantKind::Advance,
            GrantKind::Rejoin { cell: 3, episode: 4 },
            GrantKind::End,
            GrantKind::Abandon,
        ] {
            let e = GrantEntry { slot: 5, at: Instant::new(10, 1), kind, until: Instant::new(12, 0), hand_over: true };
            assert_eq!(decode_entry(&encode_entry(&e)), Ok(e));
        }
        let mut w = encode_entry(&GrantEntry::at(5, Instant::new(10, 1), GrantKind::Advance));
        w.until_micro = 1;
        assert_eq!(decode_entry(&w).unwrap_err().field, "until_us", "a bound that allows nothing");
        let at = Instant::new(10, 1);
        let window = (at, Instant::new(10, 9));
        let r = Report {
            slot: 2,
            has_next: true,
            next: Instant::new(11, 0),
            at: Instant::new(10, 3),
            sent_to: FedSet::of([FedId(0), FedId(2)]),
            handed_off: true,
            handoff_until: Instant::ZERO,
            restart: true,
            finished: false,
        };
        let three = FedSet::first(3);
        assert_eq!(decode_report(&encode_report(&r), window, three), Ok(r));
        let mut w = encode_report(&r);
        w.next_us = 10;
        w.next_micro = 3;
        assert_eq!(decode_report(&w, window, three).unwrap_err().field, "next_us");
        w = encode_report(&r);
        w.flags |= 0x80;
        assert_eq!(decode_report(&w, window, three).unwrap_err().field, "flags");
        assert_eq!(decode_report(&encode_report(&r), window, FedSet::first(2)).unwrap_err().field, "sent_to");
        // A chain may not reach the bound, nor start before the grant.
        for micro in [0, 9] {
            w = encode_report(&r);
            w.at_micro = micro;
            assert_eq!(decode_report(&w, window, three).unwrap_err().field, "at_us", "micro {micro}");
        }
        w = encode_report(&r);
        w.sent_to = Bits::EMPTY.words();
        assert_eq!(decode_report(&w, window, three).unwrap_err().field, "flags", "a hand-over to nobody");
    }

    /// A team of 250 AUVs: sets name federates and AUVs beyond the old
    /// 64-bit masks, and still nothing outside the team.
    #[test]
    fn sets_of_a_team_of_250_round_trip_and_are_checked() {
        let at = Instant::new(10, 1);
        let window = (at, at.next_micro());
        let team = FedSet::first(254);
        let r = Report {
            slot: 0,
            has_next: false,
            next: Instant::ZERO,
            at,
            sent_to: FedSet::of([FedId(2), FedId(70), FedId(253)]),
            handed_off: false,
            handoff_until: Instant::ZERO,
            restart: false,
            finished: false,
        };
        assert_eq!(decode_report(&encode_report(&r), window, team), Ok(r));
        let e = decode_report(&encode_report(&r), window, FedSet::first(253)).unwrap_err();
        assert!(e.field == "sent_to" && e.why.contains("253"), "{e}");
        let big = Partners::of([1, 64, 130, 250]);
        let m = env(Body::Linked { partner: big, complete_us: 5 }, 2, 4);
        assert_eq!(decode(&encode(&m), FedId(4), 250).unwrap().body, m.body);
        let e = decode(&encode(&m), FedId(4), 249).unwrap_err();
        assert!(e.field == "partner" && e.why.contains("250"), "{e}");
        let mut w = encode(&m);
        w.partner = Bits::one(0).words();
        assert_eq!(decode(&w, FedId(4), 250).unwrap_err().field, "partner", "AUV 0 does not exist");
    }

    /// [`receivers`] lists exactly the receivers [`may_send`] allows some message to.
    #[test]
    fn receivers_are_who_may_be_sent_to() {
        let bodies: Vec<Body> = every_message().into_iter().map(|m| m.body).collect();
        for from in Role::all(3) {
            let allowed: Vec<Role> =
                Role::all(3).into_iter().filter(|to| bodies.iter().any(|b| may_send(from, *to, b))).collect();
            assert_eq!(receivers(from, 3), allowed, "{from}");
        }
    }
}
