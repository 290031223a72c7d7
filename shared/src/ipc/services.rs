//! Service names, sizes and port construction, in one place so every process
//! opens every service with the same settings.
//!
//! Services (each pub/sub has an event service of the same name beside it,
//! where it needs waking):
//! - `auvsim/grant/<fed>`: clock → federate, one per federate (pub/sub + event);
//! - `auvsim/done`: federates → clock (pub/sub + event);
//! - `auvsim/inbox/<fed>`: any federate → federate (pub/sub only: the grant wakes).

use super::wire::{DoneMsg, GrantMsg};
use super::Ctx;
use crate::ids::{FedId, Role};
use crate::msg::Envelope;
use iceoryx2::config::Config;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::event::PortFactory as EventFactory;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubFactory;
use std::fmt::Debug;

pub type Srv = ipc::Service;

/// The iceoryx2 config of a run: its own prefix, so runs never collide.
pub fn config(prefix: &str) -> anyhow::Result<Config> {
    let mut cfg = Config::default();
    cfg.global.prefix = FileName::new(prefix.as_bytes()).ctx("iceoryx2 prefix")?;
    Ok(cfg)
}

/// A node with iceoryx2's own signal handling off (the launcher owns signals).
pub fn node(cfg: &Config, name: &str) -> anyhow::Result<Node<Srv>> {
    NodeBuilder::new()
        .name(&NodeName::new(name).ctx("node name")?)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .config(cfg)
        .create::<Srv>()
        .ctx("create iceoryx2 node")
}

/// Service sizes for a team, set explicitly (iceoryx2's defaults are small).
#[derive(Clone, Copy, Debug)]
pub struct Sizing {
    pub n_feds: usize,
    pub n_auvs: usize,
}

impl Sizing {
    pub fn new(n_auvs: usize) -> Self {
        Sizing {
            n_feds: Role::all(n_auvs).len(),
            n_auvs,
        }
    }

    /// Every federate process plus the clock, plus room for a benchmark probe.
    fn max_nodes(&self) -> usize {
        self.n_feds + 3
    }

    /// Per publisher→subscriber queue: the most one sender sends one receiver
    /// in one grant (the satellite gate forwards ≤ 2 per AUV to the planner).
    fn inbox_buffer(&self) -> usize {
        4 * self.n_auvs + 16
    }

    fn pubsub<T: Debug + ZeroCopySend>(
        &self,
        node: &Node<Srv>,
        name: &str,
        max_publishers: usize,
        buffer: usize,
    ) -> anyhow::Result<PubSubFactory<Srv, T, ()>> {
        node.service_builder(&ServiceName::new(name).ctx("service name")?)
            .publish_subscribe::<T>()
            .max_publishers(max_publishers)
            .max_subscribers(1)
            .max_nodes(self.max_nodes())
            .subscriber_max_buffer_size(buffer)
            .subscriber_max_borrowed_samples(4)
            .history_size(0)
            .enable_safe_overflow(false)
            .open_or_create()
            .ctx(name)
    }

    fn event(
        &self,
        node: &Node<Srv>,
        name: &str,
        max_notifiers: usize,
    ) -> anyhow::Result<EventFactory<Srv>> {
        node.service_builder(&ServiceName::new(name).ctx("service name")?)
            .event()
            .max_notifiers(max_notifiers)
            .max_listeners(1)
            .max_nodes(self.max_nodes())
            .open_or_create()
            .ctx(name)
    }

    pub fn grant(
        &self,
        node: &Node<Srv>,
        fed: FedId,
    ) -> anyhow::Result<PubSubFactory<Srv, GrantMsg, ()>> {
        self.pubsub(node, &grant_name(fed), 1, 4)
    }
    pub fn grant_event(&self, node: &Node<Srv>, fed: FedId) -> anyhow::Result<EventFactory<Srv>> {
        self.event(node, &grant_name(fed), 1)
    }
    pub fn done(&self, node: &Node<Srv>) -> anyhow::Result<PubSubFactory<Srv, DoneMsg, ()>> {
        self.pubsub(node, DONE, self.n_feds, 4)
    }
    pub fn done_event(&self, node: &Node<Srv>) -> anyhow::Result<EventFactory<Srv>> {
        self.event(node, DONE, self.n_feds)
    }
    pub fn inbox(
        &self,
        node: &Node<Srv>,
        fed: FedId,
    ) -> anyhow::Result<PubSubFactory<Srv, Envelope, ()>> {
        self.pubsub(node, &inbox_name(fed), self.n_feds, self.inbox_buffer())
    }
}

const DONE: &str = "auvsim/done";

fn slug(fed: FedId) -> String {
    fed.to_string().replace(':', "-")
}

pub fn grant_name(fed: FedId) -> String {
    format!("auvsim/grant/{}", slug(fed))
}

pub fn inbox_name(fed: FedId) -> String {
    format!("auvsim/inbox/{}", slug(fed))
}
