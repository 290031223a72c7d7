//! The live view's HTTP server: GET only, one request per connection, with
//! every resource bounded whatever the clients do.
//!
//! A fixed pool of [`WORKERS`] threads answers; accepted connections wait in
//! a queue of [`QUEUED`] and a connection that finds the queue full is
//! closed at once, so open descriptors and threads never grow with the
//! number of clients. A client gets [`READ_TIMEOUT`] to send its request
//! head (at most [`MAX_HEAD`] bytes) and [`WRITE_TIMEOUT`] to take the
//! answer, so idle connections cannot hold a worker. An accept error
//! (EMFILE under a low `ulimit -n`, ECONNABORTED) is waited out, never a
//! panic: the server keeps serving once descriptors are free again.

use std::io::{Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

/// Threads that answer requests.
pub(crate) const WORKERS: usize = 4;
/// Accepted connections waiting for a worker; more are closed at once.
pub(crate) const QUEUED: usize = 32;
/// How long a client may take to send its request head.
pub(crate) const READ_TIMEOUT: Duration = Duration::from_secs(2);
/// How long a client may take to read the answer.
pub(crate) const WRITE_TIMEOUT: Duration = Duration::from_secs(10);
/// The longest request head read.
pub(crate) const MAX_HEAD: usize = 8 * 1024;
/// The pause after an accept error before accepting again.
const ACCEPT_BACKOFF: Duration = Duration::from_millis(50);

/// An answer: status, content type, body.
pub(crate) struct Answer {
    pub status: u16,
    pub content_type: &'static str,
    pub body: String,
}

impl Answer {
    pub(crate) fn text(status: u16, body: &str) -> Answer {
        Answer { status, content_type: "text/plain; charset=utf-8", body: body.into() }
    }
}

/// Answers a request's path (with its query) to a GET.
pub(crate) type Handler = dyn Fn(&str) -> Answer + Send + Sync;

/// The running server; [`Server::stop`] ends every thread.
pub(crate) struct Server {
    addr: SocketAddr,
    closing: Arc<AtomicBool>,
    threads: Vec<JoinHandle<()>>,
    accept: Option<JoinHandle<()>>,
}

impl Server {
    /// Binds 127.0.0.1:`port` (0: any free port) and starts the threads.
    pub(crate) fn start(port: u16, handler: Arc<Handler>) -> std::io::Result<Server> {
        let listener = TcpListener::bind(("127.0.0.1", port))?;
        let addr = listener.local_addr()?;
        let closing = Arc::new(AtomicBool::new(false));
        let (tx, rx) = mpsc::sync_channel::<TcpStream>(QUEUED);
        let rx = Arc::new(Mutex::new(rx));
        let mut server = Server { addr, closing: closing.clone(), threads: Vec::new(), accept: None };
        for k in 0..WORKERS {
            let (rx, handler) = (rx.clone(), handler.clone());
            let t = std::thread::Builder::new().name(format!("live-http-{k}")).spawn(move || loop {
                let next = rx.lock().unwrap_or_else(|p| p.into_inner()).recv();
                let Ok(stream) = next else { break };
                let _ = serve(stream, &*handler);
            });
            match t {
                Ok(t) => server.threads.push(t),
                Err(e) => {
                    server.stop();
                    return Err(e);
                }
            }
        }
        let accept = std::thread::Builder::new().name("live-accept".into()).spawn(move || {
            for conn in listener.incoming() {
                if closing.load(Ordering::SeqCst) {
                    break;
                }
                match conn {
                    // A full queue closes the connection (dropped here).
                    Ok(stream) => drop(tx.try_send(stream)),
                    Err(_) => std::thread::sleep(ACCEPT_BACKOFF),
                }
            }
        });
        match accept {
            Ok(t) => server.accept = Some(t),
            Err(e) => {
                server.stop();
                return Err(e);
            }
        }
        Ok(server)
    }

    pub(crate) fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// Stops accepting, lets the workers finish what they hold, joins them.
    pub(crate) fn stop(&mut self) {
        self.closing.store(true, Ordering::SeqCst);
        // Wakes the accept thread out of accept(2); it then sees `closing`
        // and drops the queue, which ends the workers. If no connection can
        // be made (no descriptor left), it is left to end with the process.
        let woken = TcpStream::connect_timeout(&self.addr, Duration::from_secs(1)).is_ok();
        if let Some(t) = self.accept.take() {
            if !woken {
                return;
            }
            let _ = t.join();
        }
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        if self.accept.is_some() || !self.threads.is_empty() {
            self.stop();
        }
    }
}

/// Reads one request head and writes one answer; the connection then closes.
fn serve(mut stream: TcpStream, handler: &Handler) -> std::io::Result<()> {
    stream.set_read_timeout(Some(READ_TIMEOUT))?;
    stream.set_write_timeout(Some(WRITE_TIMEOUT))?;
    let answer = match read_head(&mut stream)? {
        Some(head) => match request_target(&head) {
            Some(("GET", target)) => handler(target),
            Some(_) => Answer::text(405, "GET only"),
            None => Answer::text(400, "bad request"),
        },
        None => Answer::text(431, "request head too large"),
    };
    let reason = match answer.status {
        200 => "OK",
        400 => "Bad Request",
        404 => "Not Found",
        405 => "Method Not Allowed",
        431 => "Request Header Fields Too Large",
        _ => "",
    };
    let head = format!(
        "HTTP/1.1 {} {reason}\r\nContent-Type: {}\r\nContent-Length: {}\r\nCache-Control: no-store\r\nConnection: close\r\n\r\n",
        answer.status,
        answer.content_type,
        answer.body.len()
    );
    stream.write_all(head.as_bytes())?;
    stream.write_all(answer.body.as_bytes())?;
    stream.flush()
}

/// The request head up to its blank line; `None` if longer than [`MAX_HEAD`].
fn read_head(stream: &mut TcpStream) -> std::io::Result<Option<String>> {
    let mut head = Vec::with_capacity(512);
    let mut buf = [0u8; 1024];
    loop {
        let n = stream.read(&mut buf)?;
        if n == 0 {
            break;
        }
        head.extend_from_slice(&buf[..n]);
        if head.windows(4).any(|w| w == b"\r\n\r\n") || head.windows(2).any(|w| w == b"\n\n") {
            break;
        }
        if head.len() > MAX_HEAD {
            return Ok(None);
        }
    }
    Ok(Some(String::from_utf8_lossy(&head).into_owned()))
}

/// (method, target) of a request line `GET /path?q HTTP/1.1`.
fn request_target(head: &str) -> Option<(&str, &str)> {
    let mut words = head.lines().next()?.split_whitespace();
    let (method, target, version) = (words.next()?, words.next()?, words.next()?);
    (version.starts_with("HTTP/") && target.starts_with('/')).then_some((method, target))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_request_line_gives_method_and_target() {
        assert_eq!(request_target("GET /events?from=3 HTTP/1.1\r\nHost: x\r\n\r\n"), Some(("GET", "/events?from=3")));
        assert_eq!(request_target("POST / HTTP/1.0\r\n\r\n"), Some(("POST", "/")));
        assert_eq!(request_target("GET\r\n\r\n"), None);
        assert_eq!(request_target("GET x HTTP/1.1\r\n\r\n"), None);
    }

    #[test]
    fn idle_connections_beyond_the_queue_do_not_stop_the_server() {
        let handler: Arc<Handler> = Arc::new(|t: &str| Answer::text(200, t));
        let mut server = Server::start(0, handler).unwrap();
        // More idle connections than workers and queue together.
        let idle: Vec<TcpStream> =
            (0..(WORKERS + QUEUED) * 3).filter_map(|_| TcpStream::connect(server.addr()).ok()).collect();
        assert!(idle.len() > WORKERS + QUEUED);
        // Once the flood is gone, the server answers again. A connection
        // accepted while the queue still holds the flood's dead sockets is
        // closed (that is the bound), so a client may have to retry while the
        // workers drain them; within a few read timeouts it is answered.
        drop(idle);
        let get = || -> std::io::Result<String> {
            let mut s2 = TcpStream::connect(server.addr())?;
            s2.set_read_timeout(Some(READ_TIMEOUT * 4))?;
            write!(s2, "GET /x HTTP/1.0\r\n\r\n")?;
            let mut text = String::new();
            s2.read_to_string(&mut text)?;
            Ok(text)
        };
        let deadline = std::time::Instant::now() + READ_TIMEOUT * 4;
        let text = loop {
            match get() {
                Ok(text) if !text.is_empty() => break text,
                other if std::time::Instant::now() > deadline => panic!("not answered after the flood: {other:?}"),
                _ => std::thread::sleep(Duration::from_millis(20)),
            }
        };
        assert!(text.starts_with("HTTP/1.1 200"), "{text}");
        assert!(text.ends_with("/x"), "{text}");
        server.stop();
    }
}
