//! The zenoh side: one session to one peer at one explicit endpoint (no
//! scouting, no gossip: nothing goes to any other address), one reliable,
//! blocking, ordered publisher per direction, and the peer's liveliness
//! token to notice its loss. What arrives is handed to one channel, in
//! order, with the peer's coming and going among it.

use super::frame::Frame;
use std::sync::mpsc;
use std::time::Duration;
use zenoh::Wait;

/// zenoh's own lease (keep-alives four times per lease): a peer that
/// closed its socket (a killed process) is seen gone at once.
const LEASE: Duration = Duration::from_millis(2000);
/// How long the link may stay silent before it counts as lost (a cut
/// cable, a host gone): each side sends a [`Frame::Beat`] every [`BEAT`].
/// Below the clock's round budget (2 s), so a run names the link, not a
/// federate that did not answer. zenoh's lease alone took 4–12 s here.
pub const SILENCE: Duration = Duration::from_millis(1000);
const BEAT: Duration = Duration::from_millis(200);

/// Which end of the link this process is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Side {
    /// `connect`: this host's side, which plays the role for the run.
    Near,
    /// `serve`: the other host, which runs the real federate.
    Far,
}

impl Side {
    fn name(self) -> &'static str {
        match self {
            Side::Near => "near",
            Side::Far => "far",
        }
    }
    fn other(self) -> Side {
        match self {
            Side::Near => Side::Far,
            Side::Far => Side::Near,
        }
    }
}

/// What the link hands the relay, in arrival order.
#[derive(Debug)]
pub enum Event {
    /// A frame's bytes (not yet decoded).
    Frame(Vec<u8>),
    /// The peer's liveliness token appeared: it is connected and subscribed.
    PeerUp,
    /// The peer's token went away, or it was silent for [`SILENCE`].
    PeerGone,
}

/// The zenoh config of one end: peer mode, one endpoint, nothing else, and
/// one session at a time (a second run that connects to a busy `serve` is
/// refused instead of disturbing the run it serves).
pub fn config_json(side: Side, endpoint: &str) -> String {
    let ep = serde_json::to_string(endpoint).unwrap_or_default();
    let (listen, connect) = match side {
        Side::Far => (format!("[{ep}]"), "[]".to_string()),
        Side::Near => ("[]".to_string(), format!("[{ep}]")),
    };
    format!(
        r#"{{
  mode: "peer",
  listen: {{ endpoints: {listen} }},
  connect: {{ endpoints: {connect}, timeout_ms: 10000, exit_on_failure: true }},
  scouting: {{ multicast: {{ enabled: false }}, gossip: {{ enabled: false }} }},
  adminspace: {{ enabled: false }},
  transport: {{ unicast: {{ max_sessions: 1 }}, link: {{ tx: {{ lease: {lease}, keep_alive: 4 }} }} }}
}}"#,
        lease = LEASE.as_millis()
    )
}

/// Checks an endpoint given on the command line: `tcp/HOST:PORT` only.
pub fn check_endpoint(endpoint: &str) -> Result<(), String> {
    let Some(rest) = endpoint.strip_prefix("tcp/") else {
        return Err(format!("endpoint `{endpoint}`: only tcp/HOST:PORT is supported"));
    };
    let port = rest.rsplit_once(':').map(|(h, p)| (h, p.parse::<u16>()));
    match port {
        Some((h, Ok(_))) if !h.is_empty() => Ok(()),
        _ => Err(format!("endpoint `{endpoint}`: not tcp/HOST:PORT")),
    }
}

/// An open link: the session, this side's publisher and token, and the
/// subscribers that feed [`Link::events`].
pub struct Link {
    /// The endpoint given (for messages).
    pub endpoint: String,
    session: zenoh::Session,
    publisher: std::sync::Arc<zenoh::pubsub::Publisher<'static>>,
    _token: zenoh::liveliness::LivelinessToken,
    _frames: zenoh::pubsub::Subscriber<()>,
    _peer: zenoh::pubsub::Subscriber<()>,
    events: mpsc::Receiver<Event>,
    /// When anything last came from the peer (none before it appeared).
    heard: std::cell::Cell<Option<std::time::Instant>>,
    beating: std::sync::Arc<std::sync::atomic::AtomicBool>,
    beat: Option<std::thread::JoinHandle<()>>,
}

impl Link {
    /// Opens the session (listening on the far side, connecting within
    /// 10 s on the near side), declares both directions and starts the beat.
    pub fn open(side: Side, endpoint: &str) -> anyhow::Result<Link> {
        let cfg = zenoh::Config::from_json5(&config_json(side, endpoint))
            .map_err(|e| anyhow::anyhow!("zenoh config for {endpoint}: {e}"))?;
        let session = zenoh::open(cfg).wait().map_err(|e| match side {
            // zenoh's own words name its source file: ours name the fix.
            Side::Near => anyhow::anyhow!(
                "cannot reach the bridge at {endpoint} within 10 s (is `auvsim-bridge serve --listen {endpoint}` \
                 running there, not busy with another run, and the port open?)"
            ),
            Side::Far => anyhow::anyhow!("cannot listen on {endpoint}: {e}"),
        })?;
        let (tx, events) = mpsc::channel();
        let zerr = |e: zenoh::Error| anyhow::anyhow!("zenoh on {endpoint}: {e}");
        // Subscribers before the token: a peer that sees the token knows
        // this side's subscriber exists (zenoh keeps declarations in order).
        let frames_tx = tx.clone();
        let frames = session
            .declare_subscriber(key(side.other()))
            .callback(move |s| {
                let _ = frames_tx.send(Event::Frame(s.payload().to_bytes().into_owned()));
            })
            .wait()
            .map_err(zerr)?;
        let peer = session
            .liveliness()
            .declare_subscriber(token_key(side.other()))
            .history(true)
            .callback(move |s| {
                let _ = tx.send(match s.kind() {
                    zenoh::sample::SampleKind::Put => Event::PeerUp,
                    zenoh::sample::SampleKind::Delete => Event::PeerGone,
                });
            })
            .wait()
            .map_err(zerr)?;
        let publisher = session
            .declare_publisher(key(side))
            .congestion_control(zenoh::qos::CongestionControl::Block)
            .wait()
            .map_err(zerr)?;
        let token = session.liveliness().declare_token(token_key(side)).wait().map_err(zerr)?;
        let publisher = std::sync::Arc::new(publisher);
        let beating = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(true));
        let beat = {
            let (publisher, beating) = (publisher.clone(), beating.clone());
            let beat = Frame::Beat.encode();
            std::thread::Builder::new()
                .name("link-beat".into())
                .spawn(move || {
                    while beating.load(std::sync::atomic::Ordering::SeqCst) {
                        let _ = publisher.put(beat.clone()).wait();
                        std::thread::sleep(BEAT);
                    }
                })
                .map_err(|e| anyhow::anyhow!("cannot start a thread: {e}"))?
        };
        Ok(Link {
            endpoint: endpoint.to_string(),
            session,
            publisher,
            _token: token,
            _frames: frames,
            _peer: peer,
            events,
            heard: std::cell::Cell::new(None),
            beating,
            beat: Some(beat),
        })
    }

    /// The next event within `timeout`, beats left out; [`Event::PeerGone`]
    /// once the peer, seen before, has been silent for [`SILENCE`].
    pub fn recv(&self, timeout: Duration) -> Result<Event, mpsc::RecvTimeoutError> {
        let deadline = std::time::Instant::now() + timeout;
        loop {
            let left = deadline.saturating_duration_since(std::time::Instant::now());
            match self.events.recv_timeout(left) {
                Ok(ev) => {
                    self.heard.set(Some(std::time::Instant::now()));
                    match ev {
                        Event::Frame(b) if b == [super::frame::BEAT] => continue,
                        ev => return Ok(ev),
                    }
                }
                Err(mpsc::RecvTimeoutError::Timeout) => {
                    return match self.heard.get() {
                        Some(t) if t.elapsed() > SILENCE => Ok(Event::PeerGone),
                        _ => Err(mpsc::RecvTimeoutError::Timeout),
                    }
                }
                Err(e) => return Err(e),
            }
        }
    }

    /// A handle to send frames from another thread.
    pub fn sender(&self) -> Sender {
        Sender { publisher: self.publisher.clone(), endpoint: self.endpoint.clone() }
    }

    /// Stops the beat and closes the session.
    pub fn close(mut self) {
        self.beating.store(false, std::sync::atomic::Ordering::SeqCst);
        if let Some(b) = self.beat.take() {
            let _ = b.join();
        }
        let _ = self.session.close().wait();
    }
}

/// Sends frames on the link's one publisher (in order: one publisher, one
/// key, congestion control Block, reliable).
#[derive(Clone)]
pub struct Sender {
    publisher: std::sync::Arc<zenoh::pubsub::Publisher<'static>>,
    endpoint: String,
}

impl Sender {
    /// Publishes one frame; blocks while zenoh's queue is full.
    pub fn send(&self, frame: &Frame) -> anyhow::Result<()> {
        self.publisher.put(frame.encode()).wait().map_err(|e| anyhow::anyhow!("link to {} lost: {e}", self.endpoint))
    }
}

fn key(side: Side) -> String {
    format!("auvsim/bridge/{}", side.name())
}

fn token_key(side: Side) -> String {
    format!("auvsim/bridge/alive/{}", side.name())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn configs_parse_and_name_only_the_endpoint() {
        for side in [Side::Near, Side::Far] {
            let j = config_json(side, "tcp/10.0.0.2:7447");
            assert!(zenoh::Config::from_json5(&j).is_ok(), "{j}");
            assert!(j.contains("multicast: { enabled: false }") && j.contains("gossip: { enabled: false }"));
        }
    }

    #[test]
    fn endpoints_are_checked() {
        assert!(check_endpoint("tcp/10.0.0.2:7447").is_ok());
        assert!(check_endpoint("tcp/[::1]:7447").is_ok());
        assert!(check_endpoint("udp/10.0.0.2:7447").is_err());
        assert!(check_endpoint("tcp/10.0.0.2").is_err());
        assert!(check_endpoint("tcp/:7").is_err());
    }
}
