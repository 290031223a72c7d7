//! Service names, sizes and port construction, in one place so every process
//! opens every service with the same settings.
//!
//! Services (a pub/sub service has an event service of the same name beside
//! it where the receiver must be woken); the names carry the protocol
//! version, so a federate of another version opens none of them:
//! - `auvsim/v2/grant/<fed>`: clock, or a federate handing a slot over →
//!   federate, one per federate (pub/sub + event);
//! - `auvsim/v2/done`: federates → clock (pub/sub + event);
//! - `auvsim/v2/inbox/<fed>`: any federate → federate (pub/sub only: the grant wakes);
//! - `auvsim/tap`: every federate → any number of readers ([`crate::tap`]);
//! - `auvsim/done` with protocol 1's layout: only for the hello of a
//!   federate that speaks protocol 1, so the clock can name both versions
//!   ([`legacy_hello`]).
//!
//! The payload types are the wire contract of [`crate::wire`] (docs/PROTOCOL.md).
//!
//! Every payload is a slice (one sample per receiver per round, however many
//! episodes are in flight) with a small `#[repr(C)]` header.

use super::wire::{DoneHeader, GrantHeader, WireEnvelope, WireGrantEntry, WireReport};
use super::Ctx;
use auvsim_core::ids::{FedId, Role};
use iceoryx2::config::Config;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::event::PortFactory as EventFactory;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubFactory;
use std::fmt::Debug;

/// The iceoryx2 service flavour of every port: inter-process.
pub type Srv = ipc::Service;

/// The iceoryx2 config of a run: its own prefix, so runs never collide,
/// and this user's own root folder ([`crate::root_folder::root_folder`]), so
/// users never share one.
pub fn config(prefix: &str) -> anyhow::Result<Config> {
    let mut cfg = Config::default();
    cfg.global.prefix = FileName::new(prefix.as_bytes()).ctx("iceoryx2 prefix")?;
    // How long an open waits for a service another process is still
    // creating (iceoryx2's default, 1 s, is too short when a team of 250
    // starts at once on two cores: `HangsInCreation`). Start-up as a whole
    // is bounded by the clock's start-up budget.
    cfg.global.creation_timeout = CREATION_TIMEOUT;
    // A subscriber keeps the samples of a publisher that has gone (a
    // federate that answered the shutdown and exited) in this many expired
    // connections; iceoryx2's default, 128, drops the last answers of a
    // team of more than 128 federates that all exit at once.
    cfg.defaults.publish_subscribe.subscriber_expired_connection_buffer = 2 * auvsim_core::fedset::CAPACITY;
    let root = crate::root_folder::ensure_root_folder()?;
    cfg.global.set_root_path(&iceoryx2::prelude::Path::new(root.as_os_str().as_encoded_bytes()).ctx("iceoryx2 root")?);
    Ok(cfg)
}

/// See [`config`]: the clock's start-up budget (20 s).
const CREATION_TIMEOUT: std::time::Duration = std::time::Duration::from_secs(20);

/// A node with iceoryx2's own signal handling off (the launcher owns signals).
pub fn node(cfg: &Config, name: &str) -> anyhow::Result<Node<Srv>> {
    NodeBuilder::new()
        .name(&NodeName::new(name).ctx("node name")?)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .config(cfg)
        .create::<Srv>()
        .ctx("create iceoryx2 node")
}

/// Samples a subscriber may hold per publisher. Every federate drains its
/// queues whenever it is granted; within one round a sender sends a
/// receiver one sample per step of a hand-over cascade (docs/PROTOCOL.md
/// §3), and 8 overflowed with 50 episodes in flight. A sender whose done
/// sample finds the clock's queue full sends it again ([`send_until_taken`]).
pub const QUEUE: usize = 64;

/// Slice length a publisher starts with; it grows (power of two) on demand.
pub const INITIAL_SLICE: usize = 64;

/// The done service's name (federates → clock).
pub(crate) const DONE: &str = "auvsim/v2/done";

/// Protocol 1's done service, where a federate of protocol 1 says hello.
const V1_DONE: &str = "auvsim/done";

/// Protocol 1's report (24 bytes, `sent_to` a 64-bit mask): only so that a
/// federate of protocol 1 can open [`V1_DONE`] and be named.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, ZeroCopySend)]
#[type_name("auvsim::Report")]
pub struct V1Report {
    /// The federate's next event, µs (if HAS_NEXT).
    pub next_us: i64,
    /// The microstep of `next`.
    pub next_micro: u32,
    /// The slot of the entry it answers.
    pub slot: u16,
    /// Protocol 1's report flags.
    pub flags: u16,
    /// The federates it sent to: bit k is federate k (ids below 64 only).
    pub sent_to: u64,
}

/// Protocol 1's done service and its event.
pub type V1Done = (PubSubFactory<Srv, [V1Report], DoneHeader>, EventFactory<Srv>);

/// Service sizes for a team, set explicitly (iceoryx2's defaults are small).
#[derive(Clone, Copy, Debug)]
pub struct Sizing {
    /// Federates in the team: the four fixed ones and the AUVs.
    pub n_feds: usize,
}

impl Sizing {
    /// The sizes for a team of `n_auvs` AUVs.
    pub fn new(n_auvs: usize) -> Self {
        Sizing { n_feds: Role::all(n_auvs).len() }
    }

    /// Every federate process plus the clock, plus room for a benchmark probe.
    fn max_nodes(&self) -> usize {
        self.n_feds + 3
    }

    fn pubsub<T: Debug + ZeroCopySend, H: Debug + ZeroCopySend>(
        &self,
        node: &Node<Srv>,
        name: &str,
        max_publishers: usize,
    ) -> anyhow::Result<PubSubFactory<Srv, [T], H>> {
        node.service_builder(&ServiceName::new(name).ctx("service name")?)
            .publish_subscribe::<[T]>()
            .user_header::<H>()
            .max_publishers(max_publishers)
            .max_subscribers(1)
            .max_nodes(self.max_nodes())
            .subscriber_max_buffer_size(QUEUE)
            .subscriber_max_borrowed_samples(2)
            .history_size(0)
            .enable_safe_overflow(false)
            .open_or_create()
            .ctx(name)
    }

    fn event(&self, node: &Node<Srv>, name: &str, max_notifiers: usize) -> anyhow::Result<EventFactory<Srv>> {
        node.service_builder(&ServiceName::new(name).ctx("service name")?)
            .event()
            .max_notifiers(max_notifiers)
            .max_listeners(1)
            .max_nodes(self.max_nodes())
            .open_or_create()
            .ctx(name)
    }

    /// The grant service of federate `fed` (clock, or a federate handing over → `fed`).
    pub fn grant(
        &self,
        node: &Node<Srv>,
        fed: FedId,
    ) -> anyhow::Result<PubSubFactory<Srv, [WireGrantEntry], GrantHeader>> {
        // The clock, and every other federate for hand-overs (docs/PROTOCOL.md §3).
        self.pubsub(node, &grant_name(fed), self.n_feds)
    }

    /// The event beside `fed`'s grant service, which wakes it.
    pub fn grant_event(&self, node: &Node<Srv>, fed: FedId) -> anyhow::Result<EventFactory<Srv>> {
        self.event(node, &grant_name(fed), self.n_feds)
    }

    /// The done service (federates → clock).
    pub fn done(&self, node: &Node<Srv>) -> anyhow::Result<PubSubFactory<Srv, [WireReport], DoneHeader>> {
        self.pubsub(node, DONE, self.n_feds)
    }

    /// The event beside the done service, which wakes the clock.
    pub fn done_event(&self, node: &Node<Srv>) -> anyhow::Result<EventFactory<Srv>> {
        self.event(node, DONE, self.n_feds)
    }

    /// Protocol 1's done service and event, as protocol 1 made them (the
    /// clock makes them so that a federate of protocol 1 gets as far as
    /// its hello: [`legacy_hello`]).
    pub fn v1_done(&self, node: &Node<Srv>) -> anyhow::Result<V1Done> {
        Ok((self.pubsub(node, V1_DONE, self.n_feds)?, self.event(node, V1_DONE, self.n_feds)?))
    }

    /// The inbox of federate `fed` (any federate → `fed`; the grant wakes it).
    pub fn inbox(&self, node: &Node<Srv>, fed: FedId) -> anyhow::Result<PubSubFactory<Srv, [WireEnvelope], ()>> {
        self.pubsub(node, &inbox_name(fed), self.n_feds)
    }
}

/// A publisher of slices that grows its samples as needed and never blocks
/// (a sample that reaches nobody is reported by [`send_slice`]'s count).
pub fn slice_publisher<T: Debug + ZeroCopySend, H: Debug + ZeroCopySend>(
    factory: &PubSubFactory<Srv, [T], H>,
) -> anyhow::Result<Publisher<Srv, [T], H>> {
    factory
        .publisher_builder()
        .initial_max_slice_len(INITIAL_SLICE)
        .allocation_strategy(AllocationStrategy::PowerOfTwo)
        .backpressure_strategy(BackpressureStrategy::DiscardData)
        .create()
        .ctx("publisher")
}

/// Sends one slice with its header; returns how many subscribers it reached.
pub fn send_slice<T: Debug + ZeroCopySend + Copy, H: Debug + ZeroCopySend + Copy + Default>(
    publisher: &Publisher<Srv, [T], H>,
    header: H,
    items: &[T],
) -> anyhow::Result<usize> {
    let mut sample = publisher.loan_slice_uninit(items.len()).ctx("loan sample")?;
    *sample.user_header_mut() = header;
    sample.write_from_slice(items).send().ctx("send sample")
}

/// [`send_slice`] until a subscriber takes it: a full queue discards the
/// sample, and the receiver drains its queue as it works, so the sender
/// waits (in naps of 20 µs) up to `patience`; returns how many subscribers
/// took it (0 only when `patience` ran out: the receiver is gone or stuck).
pub fn send_until_taken<T: Debug + ZeroCopySend + Copy, H: Debug + ZeroCopySend + Copy + Default>(
    publisher: &Publisher<Srv, [T], H>,
    header: H,
    items: &[T],
    patience: std::time::Duration,
) -> anyhow::Result<usize> {
    let start = std::time::Instant::now();
    loop {
        let reached = send_slice(publisher, header, items)?;
        if reached > 0 || start.elapsed() >= patience {
            return Ok(reached);
        }
        std::thread::sleep(std::time::Duration::from_micros(20));
    }
}

fn slug(fed: FedId) -> String {
    fed.to_string().replace(':', "-")
}

/// The grant service's name for federate `fed`.
pub(crate) fn grant_name(fed: FedId) -> String {
    format!("auvsim/v2/grant/{}", slug(fed))
}

/// The inbox service's name for federate `fed`.
pub(crate) fn inbox_name(fed: FedId) -> String {
    format!("auvsim/v2/inbox/{}", slug(fed))
}

/// The first hello waiting on protocol 1's done service, as the error that
/// names both versions (`None` if none came).
pub fn legacy_hello(
    subscriber: &iceoryx2::port::subscriber::Subscriber<Srv, [V1Report], DoneHeader>,
) -> anyhow::Result<Option<String>> {
    let Some(sample) = subscriber.receive().ctx("receive protocol-1 hello")? else { return Ok(None) };
    let h = *sample.user_header();
    let who = if h.from < 64 { Role::of(FedId(h.from)).to_string() } else { format!("federate {}", h.from) };
    Ok(Some(format!(
        "{who} speaks auvsim protocol {} but this clock speaks protocol {} (its hello came on protocol 1's \
         service `{V1_DONE}`; docs/PROTOCOL.md §8)",
        h.protocol,
        super::wire::PROTOCOL_VERSION
    )))
}
