//! `--live`: the Foxglove SDK's WebSocket server, so that a running test can be watched in
//! Foxglove (*Open connection* → *Foxglove WebSocket*, `ws://127.0.0.1:8765`).
//!
//! [`LiveServer::start`] binds the server to an SDK [`Context`]; every test's
//! [`McapLogger`](super::McapLogger) then logs into that context, so the WebSocket clients get
//! the very messages the file gets (the same channels, schemas and log times), and a run without
//! `--mcap` logs to the server alone. The channels stay in the context from one test to the next
//! (a multi-pressure run), so a client keeps its subscriptions. The server speaks the Foxglove
//! WebSocket protocol (`foxglove.websocket.v1`), plain `ws://` (no TLS), and drops the oldest
//! queued messages of a client that falls behind (the SDK's backlog of 1024 messages).
//!
//! [`LiveServer::wait_for_subscriber`] (`--live-wait SECONDS`) holds the first test until a client
//! has subscribed to a channel (or the timeout passes, or a stop signal comes), so that a viewer
//! sees the test from its first frame: the sensors, the first particles.

use foxglove::websocket::{ChannelView, Client, ServerListener};
use foxglove::{Context, WebSocketServer, WebSocketServerHandle};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// The default address of `--live`.
pub const DEFAULT_ADDR: &str = "127.0.0.1:8765";

/// What went wrong starting the server, naming the address.
#[derive(Debug, thiserror::Error)]
pub enum LiveError {
    #[error(
        "--live {addr}: {why} (expected HOST:PORT, e.g. 127.0.0.1:8765; port 0 picks a free one)"
    )]
    Address { addr: String, why: &'static str },
    #[error("--live {addr}: cannot listen there: {source} (is another server on that port? try another port, e.g. --live 127.0.0.1:8766)")]
    Bind {
        addr: String,
        source: foxglove::FoxgloveError,
    },
    #[error("--live-wait {seconds}: must be a positive number of seconds")]
    Wait { seconds: f64 },
}

/// Counts the subscriptions the server's clients make.
#[derive(Default)]
struct Subscriptions(AtomicUsize);

impl ServerListener for Subscriptions {
    fn on_subscribe(&self, _client: Client, _channel: ChannelView) {
        self.0.fetch_add(1, Ordering::SeqCst);
    }
}

struct Inner {
    ctx: Arc<Context>,
    handle: Mutex<Option<WebSocketServerHandle>>,
    host: String,
    port: u16,
    subscriptions: Arc<Subscriptions>,
    wait: Option<Duration>,
    waited: AtomicBool,
}

/// A running live server (cheap to clone: the clones share it).
#[derive(Clone)]
pub struct LiveServer(Arc<Inner>);

/// `HOST:PORT` of `--live`.
pub fn parse_addr(addr: &str) -> Result<(String, u16), LiveError> {
    let bad = |why| LiveError::Address {
        addr: addr.to_string(),
        why,
    };
    let (host, port) = addr.rsplit_once(':').ok_or_else(|| bad("no port"))?;
    let host = host.trim_start_matches('[').trim_end_matches(']');
    if host.is_empty() {
        return Err(bad("no host"));
    }
    let port = port
        .parse::<u16>()
        .map_err(|_| bad("the port is not a number from 0 to 65535"))?;
    Ok((host.to_string(), port))
}

/// `--live-wait SECONDS` as a duration.
pub fn wait_duration(seconds: f64) -> Result<Duration, LiveError> {
    if seconds.is_finite() && seconds > 0.0 && seconds < 1e9 {
        Ok(Duration::from_secs_f64(seconds))
    } else {
        Err(LiveError::Wait { seconds })
    }
}

impl LiveServer {
    /// Start the server on `addr` (`HOST:PORT`); with `wait`, the first test waits that long
    /// at most for a client's subscription ([`LiveServer::wait_for_subscriber`]).
    pub fn start(addr: &str, wait: Option<Duration>) -> Result<LiveServer, LiveError> {
        let (host, port) = parse_addr(addr)?;
        let ctx = Context::new();
        let subscriptions = Arc::new(Subscriptions::default());
        let handle = WebSocketServer::new()
            .name(format!("demae {}", env!("CARGO_PKG_VERSION")))
            .context(&ctx)
            .listener(subscriptions.clone())
            .bind(host.clone(), port)
            .start_blocking()
            .map_err(|source| LiveError::Bind {
                addr: addr.to_string(),
                source,
            })?;
        let port = handle.port();
        Ok(LiveServer(Arc::new(Inner {
            ctx,
            handle: Mutex::new(Some(handle)),
            host,
            port,
            subscriptions,
            wait,
            waited: AtomicBool::new(false),
        })))
    }

    /// The context the loggers log into.
    pub fn context(&self) -> Arc<Context> {
        self.0.ctx.clone()
    }

    /// The address clients connect to, `ws://HOST:PORT` (the port the server got, for port 0).
    pub fn url(&self) -> String {
        let host = if self.0.host.contains(':') {
            format!("[{}]", self.0.host)
        } else {
            self.0.host.clone()
        };
        format!("ws://{host}:{}", self.0.port)
    }

    /// The port the server listens on.
    pub fn port(&self) -> u16 {
        self.0.port
    }

    /// Clients connected now.
    pub fn client_count(&self) -> usize {
        self.0
            .handle
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .as_ref()
            .map_or(0, |h| h.client_count())
    }

    /// Subscriptions made so far by all clients.
    pub fn subscriptions(&self) -> usize {
        self.0.subscriptions.0.load(Ordering::SeqCst)
    }

    /// The first time it is called with a wait set: block until a client has subscribed to a
    /// channel (then 0.2 s more, for the rest of its subscriptions), the wait passes, or `stop`
    /// holds a non-zero value. True if a client subscribed; later calls return at once.
    pub fn wait_for_subscriber(&self, stop: Option<&AtomicUsize>) -> bool {
        let Some(wait) = self.0.wait else {
            return self.subscriptions() > 0;
        };
        if self.0.waited.swap(true, Ordering::SeqCst) {
            return self.subscriptions() > 0;
        }
        let start = Instant::now();
        while start.elapsed() < wait {
            if self.subscriptions() > 0 {
                std::thread::sleep(Duration::from_millis(200));
                return true;
            }
            if stop.is_some_and(|s| s.load(Ordering::SeqCst) != 0) {
                return false;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        false
    }

    /// Stop the server (its clients are disconnected); later calls do nothing.
    pub fn stop(&self) {
        let h = self
            .0
            .handle
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .take();
        if let Some(h) = h {
            h.stop().wait_blocking();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn addresses_parse_or_name_the_fault() {
        assert_eq!(
            parse_addr("127.0.0.1:8765").unwrap(),
            ("127.0.0.1".into(), 8765)
        );
        assert_eq!(parse_addr("[::1]:0").unwrap(), ("::1".into(), 0));
        let e = parse_addr("127.0.0.1").unwrap_err().to_string();
        assert!(e.contains("--live 127.0.0.1: no port"), "{e}");
        let e = parse_addr("localhost:99999").unwrap_err().to_string();
        assert!(
            e.contains("localhost:99999") && e.contains("not a number"),
            "{e}"
        );
        assert!(parse_addr(":8765").is_err());
        assert!(wait_duration(0.0).is_err() && wait_duration(f64::NAN).is_err());
        assert_eq!(wait_duration(1.5).unwrap(), Duration::from_millis(1500));
    }

    #[test]
    fn a_port_in_use_is_an_error_naming_the_address() {
        let first = LiveServer::start("127.0.0.1:0", None).unwrap();
        let addr = format!("127.0.0.1:{}", first.port());
        let e = LiveServer::start(&addr, None).err().expect("port in use");
        let msg = e.to_string();
        assert!(
            msg.contains(&addr) && msg.contains("cannot listen"),
            "{msg}"
        );
        assert_eq!(first.url(), format!("ws://{addr}"));
        assert_eq!(first.client_count(), 0);
        first.stop();
        first.stop();
    }
}
