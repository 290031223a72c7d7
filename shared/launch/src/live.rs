//! `auvsim run --live`: the replay page served on 127.0.0.1 while the run
//! goes, fed by the live tap (`auvsim-ipc` `tap.rs`).
//!
//! Two threads of the launcher: the *reader* creates the run's tap before
//! the federates start (so it sees the first round), drains it every
//! [`POLL`] and turns each record into an item of the page's data; the
//! *server* ([`server`]: a fixed pool of threads, a bounded queue, timeouts)
//! answers `GET /` with the page (every cell's geometry, no episode) and
//! `GET /events?from=N` with the items from N on.
//! The page polls. The tap is a subscriber only, so a viewer, a slow one or
//! none, changes nothing in the run; what the log holds is bounded
//! ([`MAX_ITEMS`]). Both threads end when the run does, after [`LINGER`]
//! for an open page to fetch the end.

mod server;

use crate::failed;
use crate::Failure;
use auvsim_core::ids::{FedId, Role};
use auvsim_ipc::tap::{tap_kind, TapEvent, TapReader};
use serde_json::{json, Value};
use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

/// How often the reader drains the tap (its queue holds 64 samples per
/// federate, so a round rate up to ~1000/s loses nothing).
const POLL: Duration = Duration::from_millis(15);

/// Items kept for the page (about 150 bytes each): older ones are dropped,
/// and a page that asks for them gets what is left.
pub const MAX_ITEMS: usize = 200_000;

/// Items in one answer at most.
const MAX_ANSWER: usize = 20_000;

/// How long the server keeps answering once the run has ended.
const LINGER: Duration = Duration::from_millis(1500);

/// What the page reads: items numbered from `first`, and whether the run is over.
#[derive(Default)]
struct Log {
    items: VecDeque<String>,
    first: u64,
    /// The reader's end: `None` while the run goes.
    ended: Option<String>,
}

impl Log {
    fn push(&mut self, item: String) {
        if self.items.len() == MAX_ITEMS {
            self.items.pop_front();
            self.first += 1;
        }
        self.items.push_back(item);
    }

    /// `{"first", "next", "ended", "items"}` from item `from` on.
    fn answer(&self, from: u64) -> String {
        let from = from.max(self.first);
        let skip = (from - self.first) as usize;
        let items: Vec<&str> = self.items.iter().skip(skip).take(MAX_ANSWER).map(String::as_str).collect();
        let next = from + items.len() as u64;
        let ended = match &self.ended {
            Some(why) if next == self.first + self.items.len() as u64 => json!(why),
            _ => Value::Null,
        };
        format!("{{\"first\":{},\"next\":{next},\"ended\":{ended},\"items\":[{}]}}", self.first, items.join(","))
    }
}

/// A number, or null for NaN and for an empty field.
fn num(v: f64) -> Value {
    if v.is_finite() {
        json!(v)
    } else {
        Value::Null
    }
}

/// One tap record as a page item: `["p", cell, episode, point]` (a track
/// point, as `replay.html` draws it), `["l", cell, episode, line]` (a trace
/// line) or `["e", cell, episode, t_us, how]` (an episode's end).
pub fn item(e: &TapEvent) -> Option<String> {
    let v = match e.kind {
        tap_kind::TRACK => {
            let Role::Auv(auv) = Role::of(FedId(e.fed)) else { return None };
            let detail = e.detail_str();
            let f: Vec<&str> = detail.split(',').collect();
            if f.len() != 8 {
                return None;
            }
            let opt = |s: &str| s.parse::<f64>().map(num).unwrap_or(Value::Null);
            let until = f[7].parse::<i64>().map(|u| json!(u)).unwrap_or(Value::Null);
            let point = json!([
                auv,
                e.t_us,
                e.t_micro,
                e.event_str(),
                f[0],
                f[1],
                num(e.x),
                num(e.y),
                opt(f[2]),
                opt(f[3]),
                opt(f[4]),
                opt(f[5]),
                f[6],
                until
            ]);
            json!(["p", e.cell, e.episode, point])
        }
        tap_kind::TRACE => {
            let line = json!([e.t_us, e.t_micro, FedId(e.fed).to_string(), e.event_str(), e.detail_str()]);
            json!(["l", e.cell, e.episode, line])
        }
        tap_kind::EPISODE_END => json!(["e", e.cell, e.episode, e.t_us, e.detail_str()]),
        _ => return None,
    };
    Some(v.to_string())
}

/// The running live view.
pub struct LiveView {
    url: String,
    stop: Arc<AtomicBool>,
    reader: Option<JoinHandle<()>>,
    server: Option<server::Server>,
}

impl LiveView {
    /// Creates the tap of the run with `prefix` and serves `page` on
    /// 127.0.0.1:`port` (0: any free port). Call before the co-sim starts.
    pub fn start(prefix: &str, n_auvs: usize, port: u16, page: String) -> Result<LiveView, Failure> {
        // The tap's node is the run's first: its shared memory is this user's first.
        auvsim_ipc::ownership::claim(prefix)
            .map_err(|e| failed(crate::supervisor::shm_full(prefix).unwrap_or_else(|| format!("--live: {e:#}"))))?;
        let log = Arc::new(Mutex::new(Log::default()));
        let stop = Arc::new(AtomicBool::new(false));

        // The reader: its ports cannot leave the thread that made them.
        let (ready_tx, ready) = mpsc::channel::<Result<(), String>>();
        let (log_r, stop_r, prefix) = (log.clone(), stop.clone(), prefix.to_string());
        let reader = std::thread::Builder::new().name("live-tap".into()).spawn(move || {
            let mut tap = match TapReader::create(&prefix, n_auvs) {
                Ok(t) => {
                    let _ = ready_tx.send(Ok(()));
                    t
                }
                Err(e) => {
                    let _ = ready_tx.send(Err(format!("{e:#}")));
                    return;
                }
            };
            let mut batch = Vec::new();
            let end = loop {
                let last = stop_r.load(Ordering::SeqCst);
                batch.clear();
                if let Err(e) = tap.drain(&mut batch) {
                    break format!("the tap failed: {e:#}");
                }
                // Publishers are read in no set order: sort what came together.
                batch.sort_by_key(|e| (e.cell, e.episode, e.t_us, e.t_micro, e.fed));
                if !batch.is_empty() {
                    let mut log = log_r.lock().unwrap_or_else(|p| p.into_inner());
                    batch.iter().filter_map(item).for_each(|i| log.push(i));
                }
                if last {
                    break "the run ended".into();
                }
                std::thread::sleep(POLL);
            };
            log_r.lock().unwrap_or_else(|p| p.into_inner()).ended = Some(end);
        });
        let reader = reader.map_err(|e| failed(format!("--live: cannot start the tap reader's thread: {e}")))?;
        match ready.recv() {
            Ok(Ok(())) => {}
            Ok(Err(e)) => return Err(failed(format!("--live: cannot open the run's tap: {e}"))),
            Err(_) => return Err(failed("--live: the tap reader ended at start")),
        }

        let handler: Arc<server::Handler> = Arc::new(move |target: &str| respond(target, &page, &log));
        let server = server::Server::start(port, handler)
            .map_err(|e| failed(format!("--live: cannot serve on 127.0.0.1:{port}: {e}")))?;
        let url = format!("http://{}/", server.addr());
        Ok(LiveView { url, stop, reader: Some(reader), server: Some(server) })
    }

    /// The page's address, `http://127.0.0.1:PORT/`.
    pub fn url(&self) -> &str {
        &self.url
    }

    /// The run is over: the reader takes what is left, the server answers
    /// a little longer, both end. Returns once the tap is closed.
    pub fn finish(mut self) {
        self.stop.store(true, Ordering::SeqCst);
        if let Some(r) = self.reader.take() {
            let _ = r.join();
        }
        if let Some(mut s) = self.server.take() {
            // An open page fetches the end meanwhile.
            std::thread::sleep(LINGER);
            s.stop();
        }
    }
}

impl Drop for LiveView {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
    }
}

fn respond(target: &str, page: &str, log: &Mutex<Log>) -> server::Answer {
    let (path, query) = target.split_once('?').unwrap_or((target, ""));
    match path {
        "/" | "/index.html" => {
            server::Answer { status: 200, content_type: "text/html; charset=utf-8", body: page.to_string() }
        }
        "/events" => {
            let from = query
                .split('&')
                .find_map(|kv| kv.strip_prefix("from="))
                .and_then(|v| v.parse::<u64>().ok())
                .unwrap_or(0);
            let body = log.lock().unwrap_or_else(|p| p.into_inner()).answer(from);
            server::Answer { status: 200, content_type: "application/json", body }
        }
        _ => server::Answer::text(404, "not found"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_log_is_bounded_and_answers_from_where_it_still_holds() {
        let mut log = Log::default();
        for k in 0..(MAX_ITEMS + 5) {
            log.push(format!("{k}"));
        }
        assert_eq!(log.items.len(), MAX_ITEMS);
        let a: Value = serde_json::from_str(&log.answer(0)).unwrap();
        assert_eq!(a["first"], 5);
        assert_eq!(a["items"][0], 5);
        assert_eq!(a["items"].as_array().unwrap().len(), MAX_ANSWER);
        assert_eq!(a["ended"], Value::Null);
        log.ended = Some("the run ended".into());
        let all = (MAX_ITEMS + 5) as u64;
        let a: Value = serde_json::from_str(&log.answer(all - 1)).unwrap();
        assert_eq!((a["next"].as_u64(), a["ended"].as_str()), (Some(all), Some("the run ended")));
        // Not ended for a page that has not read everything yet.
        let a: Value = serde_json::from_str(&log.answer(0)).unwrap();
        assert_eq!(a["ended"], Value::Null);
    }

    #[test]
    fn a_track_record_becomes_the_pages_point() {
        use auvsim_core::tracks::{Mode, Track, TrackActivity, TrackEvent, TrackPoint};
        let track = Track {
            auv: 1,
            event: TrackEvent::Surfaced,
            activity: TrackActivity::Surfaced,
            mode: Mode::Plan,
            x: 2.5,
            y: -1.0,
            to: None,
            displaced: Some([0.001, -0.25]),
            partner: auvsim_core::plan::Partners::NONE,
            until_us: Some(42),
        };
        let p = TrackPoint { cell: 3, episode: 7, t_us: 1_000_000, micro: 2, seq: 0, track };
        let v: Value = serde_json::from_str(&item(&TapEvent::of_track(&p, FedId::auv(1))).unwrap()).unwrap();
        assert_eq!(
            v,
            json!([
                "p",
                3,
                7,
                [1, 1_000_000, 2, "surfaced", "surfaced", "plan", 2.5, -1.0, null, null, 0.001, -0.25, "", 42]
            ])
        );
    }
}
