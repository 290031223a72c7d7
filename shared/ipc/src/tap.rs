//! The live tap: a read-only telemetry service (`auvsim/tap`) that any
//! number of outside processes (up to [`MAX_READERS`]) may open while a run
//! goes (`auvsim watch`, the Python SDK's `auvsim_fed.tap`).
//!
//! Every federate process publishes, after each round in which it traced
//! something, its trace events of that round as slices of [`TapEvent`]s
//! (vehicle moves and surfacings with positions, rationale failures, policy
//! runs, links, satellite sessions), at most [`TAP_SLICE`] per sample; the
//! planner adds one episode-end record per episode. The service is bounded
//! and lossy by design: a reader's queue holds [`READER_QUEUE`] samples per
//! publisher and the oldest is overwritten when a reader falls behind
//! (iceoryx2's safe overflow), and the publisher never waits, so a slow,
//! absent or stuck reader can neither slow the run nor change it. While no
//! reader is attached a federate builds nothing: it only reads the reader
//! count once per round. The tap carries what the trace carries, so it is
//! on exactly when the run traces. The contract is docs/protocol/tap.md.
//!
//! [`TapReader`] is the reading end; [`tap_exists`] and [`live_nodes`] tell
//! a starting run from one that is not there.

use crate::services::Srv;
use crate::Ctx;
use auvsim_core::federate::TraceEvent;
use auvsim_core::host::Finished;
use auvsim_core::ids::FedId;
use auvsim_core::time::Instant;
use auvsim_core::tracks::TrackPoint;
use iceoryx2::identifiers::UniqueNodeId;
use iceoryx2::node::NodeView;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::subscriber::SubscriberCreateError;
use iceoryx2::prelude::*;
use iceoryx2::service::builder::publish_subscribe::PublishSubscribeOpenError;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubFactory;

/// The tap service's name.
pub(crate) const TAP: &str = "auvsim/tap";

/// Readers that may be attached at once.
pub const MAX_READERS: usize = 8;

/// Samples a reader's queue holds before the oldest is overwritten.
pub const READER_QUEUE: usize = 64;

pub use crate::wire::{tap_kind, TapEvent};

/// Copies `s` into a NUL-padded buffer, cutting at a character boundary.
fn text<const N: usize>(s: &str) -> [u8; N] {
    let mut buf = [0u8; N];
    let mut end = s.len().min(N - 1);
    while !s.is_char_boundary(end) {
        end -= 1;
    }
    buf[..end].copy_from_slice(&s.as_bytes()[..end]);
    buf
}

impl TapEvent {
    /// A trace event's record.
    pub(crate) fn of(e: &TraceEvent) -> TapEvent {
        let [x, y] = e.facts.point.unwrap_or([f64::NAN; 2]);
        TapEvent {
            t_us: e.t_us,
            t_micro: e.micro,
            cell: e.cell,
            episode: e.episode,
            fed: e.fed.0,
            kind: tap_kind::TRACE,
            x,
            y,
            event: text(&e.event),
            detail: text(&e.detail),
        }
    }

    /// A track point, `fed` the vehicle's federate. `detail` holds the
    /// point's other fields, comma separated, numbers in Rust's shortest
    /// exact form, an absent one empty:
    /// `activity,mode,to_x_km,to_y_km,dx_km,dy_km,partner,until_us`
    /// (`partner`: vehicle ids separated by spaces, as in `tracks.csv`).
    pub fn of_track(p: &TrackPoint, fed: FedId) -> TapEvent {
        let t = &p.track;
        let opt = |v: Option<f64>| v.map(|v| v.to_string()).unwrap_or_default();
        let detail = format!(
            "{},{},{},{},{},{},{},{}",
            t.activity.name(),
            t.mode.name(),
            opt(t.to.map(|v| v[0])),
            opt(t.to.map(|v| v[1])),
            opt(t.displaced.map(|v| v[0])),
            opt(t.displaced.map(|v| v[1])),
            p.partners(),
            t.until_us.map(|u| u.to_string()).unwrap_or_default(),
        );
        TapEvent {
            t_us: p.t_us,
            t_micro: p.micro,
            cell: p.cell,
            episode: p.episode,
            fed: fed.0,
            kind: tap_kind::TRACK,
            x: t.x,
            y: t.y,
            event: text(t.event.name()),
            detail: text(&detail),
        }
    }

    /// The record of an episode's end, at `at`, from federate `fed`.
    pub(crate) fn episode_end(f: &Finished, at: Instant, fed: FedId) -> TapEvent {
        TapEvent {
            t_us: at.us,
            t_micro: at.micro,
            cell: f.cell,
            episode: f.episode,
            fed: fed.0,
            kind: tap_kind::EPISODE_END,
            x: f64::NAN,
            y: f64::NAN,
            event: text("episode_end"),
            detail: text(if f.abandoned { "abandoned" } else { "completed" }),
        }
    }

    /// The event's name (its text up to the first NUL).
    pub fn event_str(&self) -> String {
        until_nul(&self.event)
    }

    /// The detail (its text up to the first NUL).
    pub fn detail_str(&self) -> String {
        until_nul(&self.detail)
    }
}

fn until_nul(b: &[u8]) -> String {
    let end = b.iter().position(|c| *c == 0).unwrap_or(b.len());
    String::from_utf8_lossy(&b[..end]).into_owned()
}

/// Opens (or creates) the tap service with the run's settings.
pub fn service(node: &Node<Srv>, n_feds: usize) -> anyhow::Result<PubSubFactory<Srv, [TapEvent], ()>> {
    node.service_builder(&ServiceName::new(TAP).ctx("service name")?)
        .publish_subscribe::<[TapEvent]>()
        .max_publishers(n_feds)
        .max_subscribers(MAX_READERS)
        .max_nodes(n_feds + 3 + MAX_READERS)
        .subscriber_max_buffer_size(READER_QUEUE)
        .subscriber_max_borrowed_samples(2)
        .history_size(0)
        .enable_safe_overflow(true)
        .open_or_create()
        .ctx(TAP)
}

/// Events in one tap sample at most; a round with more is sent as several
/// samples. It bounds what a reader's queue can hold ([`READER_QUEUE`]
/// samples of at most 256 × 264 bytes per publisher, 4.3 MB), and the
/// publisher's memory is allocated once, never grown.
pub const TAP_SLICE: usize = 256;

/// A federate's tap end. While no reader is attached it does nothing but
/// look at the reader count once per round.
pub struct TapWriter {
    publisher: Publisher<Srv, [TapEvent], ()>,
    factory: PubSubFactory<Srv, [TapEvent], ()>,
    batch: Vec<TapEvent>,
    /// Whether a reader was attached when the round began.
    readers: bool,
}

impl TapWriter {
    /// Makes the publisher (allocated once, at its full [`TAP_SLICE`] size) on the tap service.
    pub(crate) fn create(factory: PubSubFactory<Srv, [TapEvent], ()>) -> anyhow::Result<Self> {
        let publisher = factory
            .publisher_builder()
            .initial_max_slice_len(TAP_SLICE)
            .allocation_strategy(AllocationStrategy::Static)
            .create()
            .ctx("tap publisher")?;
        let mut w = TapWriter { publisher, factory, batch: Vec::new(), readers: false };
        w.begin_round();
        Ok(w)
    }

    /// Looks whether anybody reads (one read of shared memory).
    pub fn begin_round(&mut self) {
        self.readers = self.factory.dynamic_config().number_of_subscribers() > 0;
    }

    /// Adds one event to this round's batch; dropped if no reader was attached when the round began.
    pub(crate) fn push(&mut self, e: TapEvent) {
        if self.readers {
            self.batch.push(e);
        }
    }

    /// A round's trace events and track points of one slot, `me` the federate.
    pub fn record(&mut self, events: &[TraceEvent], points: &[TrackPoint], me: FedId) {
        if self.readers {
            self.batch.extend(events.iter().map(TapEvent::of));
            self.batch.extend(points.iter().map(|p| TapEvent::of_track(p, me)));
        }
    }

    /// Publishes what was recorded this round, [`TAP_SLICE`] events per
    /// sample; reaching no reader is fine.
    pub fn publish(&mut self) -> anyhow::Result<()> {
        for chunk in self.batch.chunks(TAP_SLICE) {
            crate::services::send_slice(&self.publisher, (), chunk)?;
        }
        self.batch.clear();
        Ok(())
    }
}

/// Whether the run with this iceoryx2 prefix has its tap service.
pub fn tap_exists(prefix: &str) -> anyhow::Result<bool> {
    let cfg = crate::services::config(prefix)?;
    let name = ServiceName::new(TAP).ctx("service name")?;
    Srv::does_exist(&name, &cfg, MessagingPattern::PublishSubscribe).ctx("look up the tap")
}

/// How many live iceoryx2 nodes the run with this prefix has, leaving out `except`.
pub fn live_nodes(prefix: &str, except: Option<&UniqueNodeId>) -> anyhow::Result<usize> {
    let cfg = crate::services::config(prefix)?;
    live_nodes_of(&cfg, except)
}

fn live_nodes_of(cfg: &iceoryx2::config::Config, except: Option<&UniqueNodeId>) -> anyhow::Result<usize> {
    let mut n = 0;
    Node::<Srv>::list(cfg, |state| {
        if let NodeState::Alive(view) = state {
            if Some(view.id()) != except {
                n += 1;
            }
        }
        CallbackProgression::Continue
    })
    .ctx("list the run's iceoryx2 nodes")?;
    Ok(n)
}

/// Why a tap could not be opened.
#[derive(Debug, thiserror::Error)]
pub enum TapOpenError {
    /// The run has no tap (not yet, or no longer).
    #[error("the run has no tap")]
    Missing,
    /// Every reader place is taken.
    #[error("the tap already has its {MAX_READERS} readers")]
    Full,
    /// Any other failure (iceoryx2), with its context.
    #[error("{0:#}")]
    Other(anyhow::Error),
}

/// A reader of a running co-sim's tap (`auvsim watch`): a subscriber only,
/// so it can never slow the publishers down; what it does not read in time
/// is overwritten in its own queue.
pub struct TapReader {
    // Dropped in this order: the port, then the service, then the node.
    subscriber: Subscriber<Srv, [TapEvent], ()>,
    service: PubSubFactory<Srv, [TapEvent], ()>,
    node: Node<Srv>,
    cfg: iceoryx2::config::Config,
    seen_publisher: bool,
}

impl TapReader {
    /// Attaches to the tap of the run with iceoryx2 prefix `prefix`.
    pub fn open(prefix: &str) -> Result<TapReader, TapOpenError> {
        let other = TapOpenError::Other;
        if !tap_exists(prefix).map_err(other)? {
            return Err(TapOpenError::Missing);
        }
        let cfg = crate::services::config(prefix).map_err(other)?;
        let node = crate::services::node(&cfg, "watch").map_err(other)?;
        let name = ServiceName::new(TAP).ctx("service name").map_err(other)?;
        // Only the payload type (name, size, alignment) is required: the
        // run set the sizes.
        let service = match node.service_builder(&name).publish_subscribe::<[TapEvent]>().open() {
            Ok(s) => s,
            Err(PublishSubscribeOpenError::DoesNotExist) => return Err(TapOpenError::Missing),
            Err(PublishSubscribeOpenError::ExceedsMaxNumberOfNodes) => return Err(TapOpenError::Full),
            Err(e) => return Err(other(anyhow::anyhow!("open {TAP}: {e:?}"))),
        };
        let subscriber = match service.subscriber_builder().create() {
            Ok(s) => s,
            Err(SubscriberCreateError::ExceedsMaxSupportedSubscribers) => return Err(TapOpenError::Full),
            Err(e) => return Err(other(anyhow::anyhow!("tap subscriber: {e:?}"))),
        };
        Ok(TapReader { subscriber, service, node, cfg, seen_publisher: false })
    }

    /// Creates the tap of a run about to start (with the run's settings, as
    /// its federates will open it) and attaches to it, so this reader sees
    /// the run from its first round (the launcher's `--live`).
    pub fn create(prefix: &str, n_auvs: usize) -> anyhow::Result<TapReader> {
        let cfg = crate::services::config(prefix)?;
        let node = crate::services::node(&cfg, "live")?;
        let service = service(&node, crate::services::Sizing::new(n_auvs).n_feds)?;
        let subscriber = service.subscriber_builder().create().ctx("tap subscriber")?;
        Ok(TapReader { subscriber, service, node, cfg, seen_publisher: false })
    }

    /// Moves every event waiting in the queue to `out`; returns how many it moved.
    pub fn drain(&mut self, out: &mut Vec<TapEvent>) -> anyhow::Result<usize> {
        let before = out.len();
        while let Some(sample) = self.subscriber.receive().ctx("receive from the tap")? {
            out.extend_from_slice(sample.payload());
        }
        Ok(out.len() - before)
    }

    /// Whether the run is over: every publisher of the tap is gone, or no
    /// iceoryx2 node of the run lives but this reader's (federates that
    /// were killed leave their publishers behind until the run is removed).
    /// What is still queued can be drained after.
    pub fn run_ended(&mut self) -> anyhow::Result<bool> {
        let publishers = self.service.dynamic_config().number_of_publishers();
        if publishers > 0 {
            self.seen_publisher = true;
        } else if self.seen_publisher {
            return Ok(true);
        }
        Ok(live_nodes_of(&self.cfg, Some(self.node.id()))? == 0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_is_cut_at_a_character_boundary_and_nul_padded() {
        let b: [u8; 6] = text("ab€cd");
        assert_eq!(until_nul(&b), "ab€");
        let b: [u8; 4] = text("abcdef");
        assert_eq!(until_nul(&b), "abc");
    }
}
