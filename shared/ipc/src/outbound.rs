//! What a federate process sends after its round's entries: one inbox
//! sample per receiver with everything sent to it, then the hand-overs,
//! one grant sample per receiver, after its messages (which the receiver
//! drains when the grant comes: docs/PROTOCOL.md §3).

use super::codec;
use super::record::Recorder;
use super::services::{send_until_taken, slice_publisher, Sizing, Srv};
use super::wire::{GrantHeader, WireEnvelope, WireGrantEntry};
use super::Ctx;
use auvsim_core::clock::FedSet;
use auvsim_core::ids::{FedId, Role};
use auvsim_core::msg::Envelope;
use iceoryx2::node::Node;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use std::collections::btree_map::Entry;
use std::collections::BTreeMap;
use std::time::Duration;

/// A federate's ends on another federate's grant service, to hand it slots.
struct HandoffLink {
    publisher: Publisher<Srv, [WireGrantEntry], GrantHeader>,
    notifier: Notifier<Srv>,
}

impl HandoffLink {
    fn open(sizing: &Sizing, node: &Node<Srv>, to: FedId) -> anyhow::Result<Self> {
        let publisher = slice_publisher(&sizing.grant(node, to)?)?;
        let notifier = sizing.grant_event(node, to)?.notifier_builder().create().ctx("hand-over notifier")?;
        Ok(HandoffLink { publisher, notifier })
    }
}

/// A federate's publishers to other federates' inboxes and grants.
pub struct Outbound {
    role: Role,
    /// How long a send waits for its receiver to take a full queue.
    patience: Duration,
    inboxes: BTreeMap<FedId, Publisher<Srv, [WireEnvelope], ()>>,
    handoff_links: BTreeMap<FedId, HandoffLink>,
    wire_out: Vec<WireEnvelope>,
    handoff_wire: Vec<WireGrantEntry>,
}

impl Outbound {
    /// Publishers to every inbox this role may send to, made before the
    /// hello: opening one takes milliseconds, and a gate of a team of 250
    /// opening its 250 in its first rounds took longer than a round's
    /// budget. Links to other federates' grants (hand-overs) are made on
    /// first use: most runs never hand over (more than 2 episodes in
    /// flight, or --rt-factor), and each link costs descriptors (a run
    /// under a limit of 128 ran out).
    pub fn open(
        sizing: &Sizing,
        node: &Node<Srv>,
        role: Role,
        n_auvs: u16,
        patience: Duration,
    ) -> anyhow::Result<Self> {
        let mut inboxes = BTreeMap::new();
        for to in codec::receivers(role, n_auvs) {
            inboxes.insert(to.id(), slice_publisher(&sizing.inbox(node, to.id())?)?);
        }
        Ok(Outbound {
            role,
            patience,
            inboxes,
            handoff_links: BTreeMap::new(),
            wire_out: Vec::new(),
            handoff_wire: Vec::new(),
        })
    }

    /// One sample per receiver, with everything sent to it this round.
    /// Receivers in id order, each sample in the order sent (no sort: an
    /// envelope is large, and moving it costs more than a second look).
    /// `Ok(Some(to))` names a receiver that did not take its sample.
    pub fn messages(
        &mut self,
        sizing: &Sizing,
        node: &Node<Srv>,
        sent: &[Envelope],
        recorder: &mut Recorder,
    ) -> anyhow::Result<Option<FedId>> {
        for to in FedSet::of(sent.iter().map(|m| m.to)).iter() {
            let publisher = match self.inboxes.entry(to) {
                Entry::Occupied(e) => e.into_mut(),
                Entry::Vacant(v) => v.insert(slice_publisher(&sizing.inbox(node, to)?)?),
            };
            self.wire_out.clear();
            self.wire_out.extend(sent.iter().filter(|m| m.to == to).map(codec::encode));
            if recorder.on() {
                recorder.round.sent.push((to.0, self.wire_out.clone()));
            }
            if send_until_taken(publisher, (), &self.wire_out, self.patience)? != 1 {
                return Ok(Some(to));
            }
        }
        Ok(None)
    }

    /// The hand-overs of round `round`: one grant sample per receiver.
    pub fn hand_overs(
        &mut self,
        sizing: &Sizing,
        node: &Node<Srv>,
        round: u64,
        handoffs: &mut [(FedId, WireGrantEntry)],
        notify: bool,
        recorder: &mut Recorder,
    ) -> anyhow::Result<()> {
        let role = self.role;
        handoffs.sort_by_key(|(to, _)| *to);
        for group in handoffs.chunk_by(|a, b| a.0 == b.0) {
            let to = group[0].0;
            let link = match self.handoff_links.entry(to) {
                Entry::Occupied(e) => e.into_mut(),
                Entry::Vacant(v) => v.insert(HandoffLink::open(sizing, node, to)?),
            };
            self.handoff_wire.clear();
            self.handoff_wire.extend(group.iter().map(|(_, e)| *e));
            if recorder.on() {
                recorder.round.handed_over.push((to.0, self.handoff_wire.clone()));
            }
            let handoff = GrantHeader::handoff(round, role.id().0);
            let reached = send_until_taken(&link.publisher, handoff, &self.handoff_wire, self.patience)?;
            anyhow::ensure!(reached == 1, "{role}: {to} is not listening for grants (process gone or queue full)");
            if notify {
                link.notifier.notify().ctx("notify hand-over")?;
            }
        }
        Ok(())
    }
}
