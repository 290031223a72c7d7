//! Messages between federates, as the model sees them. The in-process engine
//! moves these types; the iceoryx2 transport encodes each into its wire form
//! (`auvsim-ipc` `wire.rs`, `codec.rs`) and decodes it back exactly, so both
//! transports carry the same content.

use crate::ids::FedId;
use crate::plan::{Partners, RationaleKind};
use crate::time::{Instant, Micros};
use glam::DVec2;
use iceoryx2_bb_derive_macros::ZeroCopySend;
use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;

/// A 2-D position on the wire.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend, serde::Serialize, serde::Deserialize)]
pub struct Pos {
    /// Surface coordinate x, km.
    pub x: f64,
    /// Surface coordinate y, km.
    pub y: f64,
}

impl From<DVec2> for Pos {
    fn from(v: DVec2) -> Self {
        Pos { x: v.x, y: v.y }
    }
}
impl From<Pos> for DVec2 {
    fn from(p: Pos) -> Self {
        DVec2::new(p.x, p.y)
    }
}

/// The rationale an AUV reports as failing over the satellite.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, ZeroCopySend)]
pub struct Failing {
    /// Which rationale of the step failed.
    pub kind: RationaleKind,
    /// The location the rationale wants (P, or the AT/NEAR location).
    pub target: Pos,
    /// CANCONNECT partners (none otherwise).
    pub partner: Partners,
    /// Rendezvous id of a CANCONNECT (u32::MAX otherwise).
    pub rendezvous: u32,
}

/// What survives a crash of an AUV's mission computer (the fault plan's
/// `restart`): the hull's position from its navigation unit, and the mission
/// log kept in non-volatile memory. The planner holds it and hands it back to
/// the fresh process over the satellite (docs/FAULTS.md).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend, serde::Serialize, serde::Deserialize)]
pub struct MissionLog {
    /// The plan step in progress; it is run again from its start.
    pub step: u32,
    /// Where the hull is, km.
    pub position: Pos,
    /// Surfacings so far: the current's stream counter, so a restart never
    /// replays a draw.
    pub surfacings: u32,
    /// R-STAR-GOTO draws so far (that stream's counter).
    pub star_draws: u32,
    /// The episode's replans so far.
    pub replans: u32,
    /// Runs of each policy, by [`crate::policy::PolicyKind::index`].
    pub policy_runs: [u32; 5],
    /// Distance travelled surfaced, km.
    pub surfaced_km: f64,
    /// Distance travelled submerged, km.
    pub submerged_km: f64,
}

/// What the AUV tells the planner over the satellite.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, ZeroCopySend)]
pub struct Uplink {
    /// The calling AUV's id, 1-based.
    pub auv: u16,
    /// A fresh process asking for its plan and position after a restart.
    pub rejoin: bool,
    /// Where it is, km.
    pub position: Pos,
    /// False for a plan SATELLITE step with nothing failing.
    pub has_failure: bool,
    /// The failing rationale (meaningful only with `has_failure`).
    pub failing: Failing,
}

/// The planner's order in a satellite reply (MODEL.md §7).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, ZeroCopySend)]
pub enum Order {
    /// Hold: listen for the partner for W.
    Connect {
        /// Whom to listen for.
        partner: Partners,
        /// How long to listen, µs (W).
        limit_us: Micros,
    },
    /// Go: GOTO P, then listen for the partner for W.
    GotoConnect {
        /// P, km.
        target: Pos,
        /// Whom to listen for.
        partner: Partners,
        /// How long to listen, µs (W).
        limit_us: Micros,
    },
    /// Stay surfaced until `t_rel`, then go on after the rendezvous.
    ProceedAt {
        /// The release time, simulated µs since the episode's start.
        t_rel_us: Micros,
    },
    /// GOTO the location, then go on.
    GotoGoOn {
        /// The location, km.
        target: Pos,
    },
    /// No reply: the session failed (satellite outage or a dropped session).
    Failed,
    /// To a restarted AUV: where it is and where its plan resumes.
    Resume {
        /// The AUV's log as it was at the crash.
        log: MissionLog,
    },
    /// Hold by satellite (`[readings] eq5_hold = "satellite"`, docs/DECISIONS.md
    /// 61): call the planner again from here; that call is answered once every
    /// partner has reported from P.
    CallAgain,
}

/// Which order a planner's reply is, without its data: what the trace's
/// [`crate::federate::Facts`] carry, so that a reader tells a release
/// (`proceed_at`) from a hold without reading text.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum OrderKind {
    /// [`Order::Connect`].
    Connect,
    /// [`Order::GotoConnect`].
    GotoConnect,
    /// [`Order::ProceedAt`].
    ProceedAt,
    /// [`Order::GotoGoOn`].
    GotoGoOn,
    /// [`Order::Failed`].
    Failed,
    /// [`Order::Resume`].
    Resume,
    /// [`Order::CallAgain`].
    CallAgain,
}

impl Order {
    /// Which order it is, without its data.
    pub fn kind(&self) -> OrderKind {
        match self {
            Order::Connect { .. } => OrderKind::Connect,
            Order::GotoConnect { .. } => OrderKind::GotoConnect,
            Order::ProceedAt { .. } => OrderKind::ProceedAt,
            Order::GotoGoOn { .. } => OrderKind::GotoGoOn,
            Order::Failed => OrderKind::Failed,
            Order::Resume { .. } => OrderKind::Resume,
            Order::CallAgain => OrderKind::CallAgain,
        }
    }

    /// The place the order sends the vehicle to, or (a resume) puts it at.
    pub fn point(&self) -> Option<[f64; 2]> {
        match self {
            Order::GotoConnect { target, .. } | Order::GotoGoOn { target } => Some([target.x, target.y]),
            Order::Resume { log } => Some([log.position.x, log.position.y]),
            _ => None,
        }
    }
}

/// The content of a message.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, ZeroCopySend)]
pub enum Body {
    /// AUV → ocean: the AUV surfaces at the end of a YOYO aimed at `target`
    /// (its `count`-th surfacing), a dive from `from` that took `dive_us`
    /// (so it began at `sent - dive_us`): what an ocean whose current varies
    /// in space and time needs (docs/PROTOCOL.md).
    Surfacing {
        /// Where the YOYO was aimed, km.
        target: Pos,
        /// The AUV's surfacing counter (the current's stream).
        count: u32,
        /// Where the dive began, km.
        from: Pos,
        /// How long the dive took, µs.
        dive_us: Micros,
    },
    /// Ocean → AUV: where the current left it.
    Surfaced {
        /// The displaced position, km.
        position: Pos,
    },
    /// AUV → wifi: start listening for `partner` (every one of them) until `until_us` (inclusive).
    Listen {
        /// Whom to listen for.
        partner: Partners,
        /// Where the listener is, km (a link needs a distance below R).
        position: Pos,
        /// The end of the listen, simulated µs (inclusive).
        until_us: Micros,
    },
    /// Wifi → AUV: linked with every one of `partner`; the CONNECT completes at `complete_us`.
    Linked {
        /// The partners linked with.
        partner: Partners,
        /// When the CONNECT completes, simulated µs (link time + c_w).
        complete_us: Micros,
    },
    /// Wifi → AUV: the listen ended without a link to every partner.
    ListenExpired {
        /// The partners listened for.
        partner: Partners,
    },
    /// AUV → satellite: open a session.
    SatRequest {
        /// What the AUV tells the planner.
        uplink: Uplink,
    },
    /// Satellite → planner: the uplink, at the session's start.
    Uplinked {
        /// What the AUV told.
        uplink: Uplink,
        /// When the session ends, simulated µs.
        session_end_us: Micros,
    },
    /// Satellite → planner: the session of `auv` ends now; reply.
    SessionEnd {
        /// The calling AUV's id, 1-based.
        auv: u16,
    },
    /// Planner → satellite, and satellite → AUV: the reply.
    Reply {
        /// The AUV replied to, 1-based.
        auv: u16,
        /// The planner's order.
        order: Order,
    },
    /// A crashing AUV → planner, wifi and satellite: its mission computer is
    /// going down (the fault plan's `restart`). The gates drop its listen and
    /// session; the planner keeps the log for the rejoin.
    Crashed {
        /// Its log at the crash (default from a fresh process's hello).
        log: MissionLog,
    },
}

/// A message with its routing and ordering key.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, ZeroCopySend)]
pub struct Envelope {
    /// The episode slot this message belongs to (episodes in flight are independent).
    pub slot: u16,
    /// The episode in that slot, within its cell.
    pub episode: u32,
    /// The sender.
    pub from: FedId,
    /// The receiver.
    pub to: FedId,
    /// When it was sent; it is delivered at the next microstep.
    pub sent: Instant,
    /// Sender's counter within the episode: the last tie-break.
    pub seq: u32,
    /// The content.
    pub body: Body,
}

impl Envelope {
    /// Delivery order: (time, microstep, sender, sequence).
    pub fn order_key(&self) -> (Instant, FedId, u32) {
        (self.sent, self.from, self.seq)
    }

    /// When it is delivered: the microstep after it was sent.
    pub fn delivery(&self) -> Instant {
        self.sent.next_micro()
    }
}

impl Body {
    /// Short name for traces and per-kind counters.
    pub fn name(&self) -> &'static str {
        match self {
            Body::Surfacing { .. } => "surfacing",
            Body::Surfaced { .. } => "surfaced",
            Body::Listen { .. } => "listen",
            Body::Linked { .. } => "linked",
            Body::ListenExpired { .. } => "listen_expired",
            Body::SatRequest { .. } => "sat_request",
            Body::Uplinked { .. } => "uplinked",
            Body::SessionEnd { .. } => "session_end",
            Body::Reply { .. } => "reply",
            Body::Crashed { .. } => "crashed",
        }
    }
}
