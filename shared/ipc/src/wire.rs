//! The published wire contract (docs/PROTOCOL.md): every sample that crosses
//! a process boundary, as flat `#[repr(C)]` structs of fixed-size integers and
//! floats only. No `bool`, no Rust enum: a field that chooses is an explicit
//! integer tag, a yes/no is a bit in a `flags` word, and every struct spells
//! its padding out as named fields, so a C struct or a Python `ctypes`
//! structure with the same fields in the same order has the same layout on
//! any 64-bit little-endian machine. Each type carries an iceoryx2 type name
//! (`auvsim::…`), which iceoryx2 checks, with size and alignment, when a
//! process opens a service.
//!
//! [`layout`] lists every field's offset and size; `docs/protocol/layout.json`
//! is generated from it and checked by a Rust test and by the Python SDK's
//! test, so the two languages cannot drift. Conversion to the model's own
//! types, with the validation of everything a foreign federate sends, is in
//! [`crate::codec`].

use iceoryx2::prelude::ZeroCopySend;
use std::mem::{offset_of, size_of};

/// The protocol version a federate states in its hello. The clock ends the
/// run, naming both numbers, when a federate speaks another one.
pub const PROTOCOL_VERSION: u32 = 2;

/// The round number of the start-up hello (and of a restarted process's hello).
pub const HELLO_ROUND: u64 = u64::MAX;

/// The `from` of a grant sample the clock sent, and the `grantor` of a
/// done sample that answers one.
pub const CLOCK: u16 = u16::MAX;

/// Header of a grant sample (clock → federate, or a federate handing a
/// slot over → the receiver of its messages: docs/PROTOCOL.md §3).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("auvsim::GrantHeader")]
pub struct GrantHeader {
    /// The round this grant belongs to.
    pub round: u64,
    /// Wall microseconds to stall before answering (the fault plan's `slow`).
    pub delay_us: u64,
    /// [`grant_flags`].
    pub flags: u32,
    /// The sender's [`PROTOCOL_VERSION`].
    pub protocol: u32,
    /// Who granted: [`CLOCK`], or the id of the federate that hands over.
    pub from: u16,
    /// Padding, zero.
    pub pad0: u16,
    /// Padding, zero.
    pub pad1: u32,
}

/// Bits of [`GrantHeader::flags`].
pub mod grant_flags {
    /// Write your results, answer with an empty done sample, and exit.
    pub const SHUTDOWN: u32 = 1;
}

impl GrantHeader {
    /// The clock's grant for round `round`, asking for a stall of `delay_us` wall µs.
    pub fn round(round: u64, delay_us: u64) -> Self {
        GrantHeader { round, delay_us, flags: 0, protocol: PROTOCOL_VERSION, from: CLOCK, pad0: 0, pad1: 0 }
    }
    /// A hand-over by federate `from` within round `round`.
    pub fn handoff(round: u64, from: u16) -> Self {
        GrantHeader { from, ..GrantHeader::round(round, 0) }
    }
    /// The clock's last grant: write results, answer, exit.
    pub fn shutdown(round: u64) -> Self {
        GrantHeader { flags: grant_flags::SHUTDOWN, ..GrantHeader::round(round, 0) }
    }
    /// Whether the SHUTDOWN bit is set.
    pub fn is_shutdown(&self) -> bool {
        self.flags & grant_flags::SHUTDOWN != 0
    }
}

/// Header of a done sample (federate → clock); with round [`HELLO_ROUND`]
/// and no entries it is the hello.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("auvsim::DoneHeader")]
pub struct DoneHeader {
    /// The round of the grant it answers, or [`HELLO_ROUND`] in a hello.
    pub round: u64,
    /// The sender's federate id.
    pub from: u16,
    /// The `from` of the grant sample it answers ([`CLOCK`], or the
    /// federate that handed over); [`CLOCK`] in a hello.
    pub grantor: u16,
    /// The sender's [`PROTOCOL_VERSION`].
    pub protocol: u32,
}

/// Tags of [`WireGrantEntry::kind`].
pub mod grant_kind {
    /// Reset for episode (`cell`, `episode`) at time zero; report.
    pub const BEGIN: u16 = 1;
    /// Handle everything due at `at`; report.
    pub const ADVANCE: u16 = 2;
    /// A fresh process takes over the slot mid-episode at `at`; report.
    pub const REJOIN: u16 = 3;
    /// The episode is over: write its statistics. No report.
    pub const END: u16 = 4;
    /// The episode failed: write its trace so far, no statistics. No report.
    pub const ABANDON: u16 = 5;
}

/// One federate's work for one episode slot in one round.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, ZeroCopySend, serde::Serialize, serde::Deserialize)]
#[type_name("auvsim::GrantEntry")]
pub struct WireGrantEntry {
    /// The instant to handle, µs of simulated time.
    pub at_us: i64,
    /// The microstep of `at`.
    pub at_micro: u32,
    /// The episode slot this entry is for.
    pub slot: u16,
    /// [`grant_kind`].
    pub kind: u16,
    /// Meaningful for BEGIN and REJOIN only (zero otherwise).
    pub cell: u32,
    /// The episode's index within its cell (BEGIN and REJOIN only).
    pub episode: u32,
    /// The chain bound, exclusive (docs/PROTOCOL.md §3): `at` + one
    /// microstep allows `at` alone.
    pub until_us: i64,
    /// The microstep of `until`.
    pub until_micro: u32,
    /// [`entry_flags`].
    pub flags: u32,
}

/// Bits of [`WireGrantEntry::flags`].
pub mod entry_flags {
    /// The entry may be handed on to the receivers of what the federate
    /// sends (docs/PROTOCOL.md §3); without it, the federate only chains
    /// through its own timers.
    pub const MAY_HAND_OVER: u32 = 1;
    /// Every known bit.
    pub const ALL: u32 = MAY_HAND_OVER;
}

/// Bits of [`WireReport::flags`].
pub mod report_flags {
    /// `next_us`/`next_micro` hold the federate's own next event.
    pub const HAS_NEXT: u16 = 1;
    /// Replace this process by a fresh one, which rejoins at `next`.
    pub const RESTART: u16 = 2;
    /// It has finished its part of the episode (an AUV at END).
    pub const FINISHED: u16 = 4;
    /// It handed the slot over to every federate in `sent_to` (one grant
    /// sample each, with this round's number); they report for it.
    pub const HANDED_OFF: u16 = 8;
    /// Every known bit.
    pub const ALL: u16 = HAS_NEXT | RESTART | FINISHED | HANDED_OFF;
}

/// A federate's answer to a BEGIN, ADVANCE or REJOIN entry.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, ZeroCopySend, serde::Serialize, serde::Deserialize)]
#[type_name("auvsim::Report")]
pub struct WireReport {
    /// The federate's own next event, µs of simulated time (if HAS_NEXT).
    pub next_us: i64,
    /// The microstep of `next`.
    pub next_micro: u32,
    /// The slot of the entry it answers.
    pub slot: u16,
    /// [`report_flags`].
    pub flags: u16,
    /// The federates it sent messages to in this entry: a [`WireSet`].
    pub sent_to: WireSet,
    /// The last instant it handled: the entry's `at`, or a later instant
    /// of its own chain below the entry's bound. What it sent, it sent then.
    pub at_us: i64,
    /// The microstep of `at`.
    pub at_micro: u32,
    /// Padding, zero.
    pub pad0: u32,
}

/// A set of ids (federates, or AUVs by team number) on the wire: bit k of
/// word k / 64 is id k, words least significant first; room for the ids
/// `0..256` (`auvsim_core::fedset::CAPACITY`), so a team of up to 252 AUVs
/// (docs/PROTOCOL.md §1). A bitset rather than an id list: it is the same
/// size for every team, and the receiver checks it against the team with
/// one mask per word.
pub type WireSet = [u64; auvsim_core::fedset::WORDS];

/// A 2-D position, km.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend, serde::Serialize, serde::Deserialize)]
#[type_name("auvsim::Pos")]
pub struct WirePos {
    /// x, km.
    pub x: f64,
    /// y, km.
    pub y: f64,
}

/// Tags of [`WireEnvelope::body`]: which message it is.
pub mod body_tag {
    /// AUV → ocean: surfacing at the end of a YOYO dive.
    pub const SURFACING: u16 = 1;
    /// Ocean → AUV: where the current left it (`pos`).
    pub const SURFACED: u16 = 2;
    /// AUV → wifi: listen for `partner` at `pos` until `time_us` (inclusive).
    pub const LISTEN: u16 = 3;
    /// Wifi → AUV: linked with `partner`; the CONNECT completes at `time_us`.
    pub const LINKED: u16 = 4;
    /// Wifi → AUV: the listen for `partner` ended without a link.
    pub const LISTEN_EXPIRED: u16 = 5;
    /// AUV → satellite: open a session (the uplink fields).
    pub const SAT_REQUEST: u16 = 6;
    /// Satellite → planner: the uplink; the session ends at `time_us`.
    pub const UPLINKED: u16 = 7;
    /// Satellite → planner: the session of `auv` ends now; reply.
    pub const SESSION_END: u16 = 8;
    /// Planner → satellite → AUV: the reply to `auv` (`order`).
    pub const REPLY: u16 = 9;
    /// A crashing AUV → planner, wifi, satellite (the log fields).
    pub const CRASHED: u16 = 10;
}

/// Tags of [`WireEnvelope::order`] in a REPLY.
pub mod order_tag {
    /// Hold: listen for `partner` for `time_us` (W).
    pub const CONNECT: u16 = 1;
    /// GOTO `pos`, then listen for `partner` for `time_us` (W).
    pub const GOTO_CONNECT: u16 = 2;
    /// Stay surfaced until `time_us`, then go on after the rendezvous.
    pub const PROCEED_AT: u16 = 3;
    /// GOTO `pos`, then go on.
    pub const GOTO_GO_ON: u16 = 4;
    /// No reply: the session failed.
    pub const FAILED: u16 = 5;
    /// To a restarted AUV: its mission log (the log fields).
    pub const RESUME: u16 = 6;
    /// `[readings] eq5_hold = "satellite"`: call the planner again from here.
    pub const CALL_AGAIN: u16 = 7;
}

/// Bits of [`WireEnvelope::flags`] (SAT_REQUEST and UPLINKED).
pub mod uplink_flags {
    /// A fresh process asking for its plan and position after a restart.
    pub const REJOIN: u32 = 1;
    /// The `failing_*` fields hold the failing rationale.
    pub const HAS_FAILURE: u32 = 2;
    /// Every known bit.
    pub const ALL: u32 = REJOIN | HAS_FAILURE;
}

/// Tags of [`WireEnvelope::failing_kind`].
pub mod rationale_tag {
    /// AT: within the GPS tolerance of a location.
    pub const AT: u32 = 1;
    /// NEAR: within given x and y distances of a location.
    pub const NEAR: u32 = 2;
    /// CANCONNECT: linked with the partners.
    pub const CANCONNECT: u32 = 3;
}

/// One message between federates, flat: a routing header, the `body` tag,
/// and one field group per kind of content. Fields a message does not use
/// are zero. Which fields each tag uses is in docs/PROTOCOL.md.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend, serde::Serialize, serde::Deserialize)]
#[type_name("auvsim::Envelope")]
pub struct WireEnvelope {
    // Routing and ordering.
    /// When it was sent; it is delivered at the next microstep.
    pub sent_us: i64,
    /// The microstep of `sent`.
    pub sent_micro: u32,
    /// Sender's counter within the episode: the last tie-break.
    pub seq: u32,
    /// The episode it belongs to (its index within the cell).
    pub episode: u32,
    /// The episode slot it belongs to.
    pub slot: u16,
    /// The sender's federate id.
    pub from: u16,
    /// The receiver's federate id.
    pub to: u16,
    /// [`body_tag`].
    pub body: u16,
    /// [`order_tag`] (REPLY only).
    pub order: u16,
    /// The AUV a satellite message is about (SESSION_END, REPLY).
    pub auv: u16,
    /// SURFACING: the AUV's count of surfacings, 1-based.
    pub count: u32,
    /// [`uplink_flags`].
    pub flags: u32,
    /// The one time a message carries (see the tags), µs.
    pub time_us: i64,
    /// A partner set: AUV k is id k of the [`WireSet`].
    pub partner: WireSet,
    /// The one position a message carries (see the tags), km.
    pub pos: WirePos,
    // SURFACING: the dive that ends: from `dive_from`, planned to end at
    // `pos`, `dive_us` long (it began at `sent_us - dive_us`).
    /// SURFACING: where the dive began, km.
    pub dive_from: WirePos,
    /// SURFACING: how long the dive took, µs.
    pub dive_us: i64,
    // SAT_REQUEST and UPLINKED: the uplink.
    /// The AUV that uplinks (1-based team id).
    pub uplink_auv: u16,
    /// Padding, zero.
    pub pad0: u16,
    /// [`rationale_tag`], if `flags` has HAS_FAILURE.
    pub failing_kind: u32,
    /// The AUV's position at the uplink, km.
    pub uplink_pos: WirePos,
    /// The failing rationale's location (P, or the AT/NEAR location), km.
    pub failing_target: WirePos,
    /// The failing CANCONNECT's partners (empty otherwise).
    pub failing_partner: WireSet,
    /// Rendezvous id of a failing CANCONNECT (u32::MAX otherwise).
    pub failing_rendezvous: u32,
    // CRASHED and RESUME: the mission log.
    /// The plan step in progress; it is run again from its start.
    pub log_step: u32,
    /// The hull's position, km.
    pub log_pos: WirePos,
    /// Surfacings so far (a random stream's counter).
    pub log_surfacings: u32,
    /// R-STAR-GOTO draws so far (a random stream's counter).
    pub log_star_draws: u32,
    /// Replans so far in the episode.
    pub log_replans: u32,
    /// Runs of each replan policy so far, indexed as `PolicyKind`.
    pub log_policy_runs: [u32; 5],
    /// Distance travelled surfaced so far, km.
    pub log_surfaced_km: f64,
    /// Distance travelled submerged so far, km.
    pub log_submerged_km: f64,
}

/// One field of a wire type: name, byte offset, byte size, and its scalar
/// type (`u16`, `f64`, `[u32; 5]` …).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Field {
    /// The field's name in the Rust struct.
    pub name: &'static str,
    /// Byte offset within the struct.
    pub offset: usize,
    /// Size, bytes.
    pub size: usize,
    /// Its scalar type as written in Rust (`u16`, `[u64; 4]`, `auvsim::Pos`).
    pub ty: &'static str,
}

/// One wire type: its iceoryx2 type name, size, alignment and fields.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct TypeLayout {
    /// The iceoryx2 type name (`auvsim::…`).
    pub type_name: &'static str,
    /// Size, bytes.
    pub size: usize,
    /// Alignment, bytes.
    pub align: usize,
    /// Its fields in declaration order.
    pub fields: Vec<Field>,
}

macro_rules! layout {
    ($t:ty { $($f:ident : $ty:literal),* $(,)? }) => {{
        #[allow(unused)]
        fn size_of_field<T, F>(_: impl Fn(&T) -> &F) -> usize { size_of::<F>() }
        TypeLayout {
            // SAFETY: the derive's `type_name` only returns the literal.
            type_name: unsafe { <$t as ZeroCopySend>::type_name() },
            size: size_of::<$t>(),
            align: std::mem::align_of::<$t>(),
            fields: vec![$(Field {
                name: stringify!($f),
                offset: offset_of!($t, $f),
                size: size_of_field(|v: &$t| &v.$f),
                ty: $ty,
            }),*],
        }
    }};
}

// The live tap's record (`tap.rs` publishes and reads it).
/// Tags of [`TapEvent::kind`].
pub mod tap_kind {
    /// A trace event; `x`, `y` are the first position its detail names (NaN if none).
    pub const TRACE: u16 = 1;
    /// An episode ended (from the planner: one per episode); `detail` is
    /// `completed` or `abandoned`.
    pub const EPISODE_END: u16 = 2;
    /// A vehicle track point (a row of `tracks.csv`, `tracks.rs`): `x`, `y`
    /// its position, `event` its event, `detail` the rest of the row (see
    /// [`crate::tap::TapEvent::of_track`]).
    pub const TRACK: u16 = 3;
}

/// One telemetry record, with fixed-size, NUL-padded UTF-8 text (cut at a
/// character boundary when longer).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, ZeroCopySend)]
#[type_name("auvsim::TapEvent")]
pub struct TapEvent {
    /// Simulated time of the event, µs.
    pub t_us: i64,
    /// The microstep of `t`.
    pub t_micro: u32,
    /// The campaign cell it belongs to.
    pub cell: u32,
    /// The episode within the cell.
    pub episode: u32,
    /// The federate id it comes from.
    pub fed: u16,
    /// [`tap_kind`].
    pub kind: u16,
    /// x, km: the place a trace event names, or a track point's position (NaN if none).
    pub x: f64,
    /// y, km: as `x`.
    pub y: f64,
    /// The trace event's name (`surfaced`, `policy`, `linked`, …).
    pub event: [u8; 24],
    /// The rest of the event: its detail, or a track row's remaining fields.
    pub detail: [u8; 200],
}

/// Every wire type's layout, in the order docs/PROTOCOL.md lists them.
pub fn layout() -> Vec<TypeLayout> {
    vec![
        layout!(GrantHeader {
            round: "u64",
            delay_us: "u64",
            flags: "u32",
            protocol: "u32",
            from: "u16",
            pad0: "u16",
            pad1: "u32"
        }),
        layout!(DoneHeader { round: "u64", from: "u16", grantor: "u16", protocol: "u32" }),
        layout!(WireGrantEntry {
            at_us: "i64",
            at_micro: "u32",
            slot: "u16",
            kind: "u16",
            cell: "u32",
            episode: "u32",
            until_us: "i64",
            until_micro: "u32",
            flags: "u32"
        }),
        layout!(WireReport {
            next_us: "i64",
            next_micro: "u32",
            slot: "u16",
            flags: "u16",
            sent_to: "[u64; 4]",
            at_us: "i64",
            at_micro: "u32",
            pad0: "u32"
        }),
        layout!(WirePos { x: "f64", y: "f64" }),
        layout!(WireEnvelope {
            sent_us: "i64",
            sent_micro: "u32",
            seq: "u32",
            episode: "u32",
            slot: "u16",
            from: "u16",
            to: "u16",
            body: "u16",
            order: "u16",
            auv: "u16",
            count: "u32",
            flags: "u32",
            time_us: "i64",
            partner: "[u64; 4]",
            pos: "auvsim::Pos",
            dive_from: "auvsim::Pos",
            dive_us: "i64",
            uplink_auv: "u16",
            pad0: "u16",
            failing_kind: "u32",
            uplink_pos: "auvsim::Pos",
            failing_target: "auvsim::Pos",
            failing_partner: "[u64; 4]",
            failing_rendezvous: "u32",
            log_step: "u32",
            log_pos: "auvsim::Pos",
            log_surfacings: "u32",
            log_star_draws: "u32",
            log_replans: "u32",
            log_policy_runs: "[u32; 5]",
            log_surfaced_km: "f64",
            log_submerged_km: "f64",
        }),
        layout!(crate::wire::TapEvent {
            t_us: "i64",
            t_micro: "u32",
            cell: "u32",
            episode: "u32",
            fed: "u16",
            kind: "u16",
            x: "f64",
            y: "f64",
            event: "[u8; 24]",
            detail: "[u8; 200]",
        }),
    ]
}

/// The layout table as docs/protocol/layout.json holds it.
pub fn layout_json() -> String {
    let doc = serde_json::json!({ "protocol": PROTOCOL_VERSION, "types": layout() });
    serde_json::to_string_pretty(&doc).expect("layout serialises") + "\n"
}

#[cfg(test)]
mod tests {
    use super::*;

    /// No implicit padding anywhere: the fields tile each struct exactly,
    /// so another language's struct with the same fields matches it.
    #[test]
    fn fields_tile_every_struct_without_hidden_padding() {
        for t in layout() {
            let mut at = 0;
            for f in &t.fields {
                assert_eq!(f.offset, at, "{}.{} starts at {} (expected {at})", t.type_name, f.name, f.offset);
                at += f.size;
            }
            assert_eq!(at, t.size, "{}: fields end at {at}, size {}", t.type_name, t.size);
            assert_eq!(t.size % t.align, 0, "{}", t.type_name);
        }
    }

    /// The checked-in table is what the code says (regenerate with
    /// `AUVSIM_BLESS=1 cargo test -p auvsim-ipc layout`).
    #[test]
    fn layout_json_in_docs_matches_the_code() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../docs/protocol/layout.json");
        let now = layout_json();
        if std::env::var_os("AUVSIM_BLESS").is_some() {
            std::fs::write(path, &now).unwrap();
        }
        let kept = std::fs::read_to_string(path).unwrap_or_default();
        assert!(kept == now, "docs/protocol/layout.json is stale: rerun with AUVSIM_BLESS=1");
    }
}
