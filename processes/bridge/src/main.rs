//! `tandem-bridge`: carries the configured iceoryx2 services of a session between the xr host
//! and the robot host over zenoh, authenticated and encrypted by mutual TLS (docs/bridge.md).
//!
//! Two threads: the main one blocks on an iceoryx2 wait set over the services it sends, encodes
//! each sample and puts it on zenoh; the other blocks on zenoh's subscriber and publishes what
//! the peer sends on the local services. When the peer bridge appears (its liveliness token),
//! the latest message of each sent service (and the recent journal events) goes out again, as
//! a late joiner gets them locally. Bad messages from the network are refused with a warning
//! and dropped; the bridge keeps running. Stops cleanly on SIGINT or SIGTERM.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use anyhow::Context;
use clap::Parser;
use iceoryx2::prelude::*;
use tandem_bridge::config::{BridgeConfig, RawConfig};
use tandem_bridge::envelope::{open, seal};
use tandem_bridge::latch::Latches;
use tandem_bridge::link::{key_topic, liveliness_key, topic_key, topics_key, zenoh_config_json};
use tandem_bridge::local::{open_reader, open_writer, topic_types, LocalError, LocalWriter};
use tandem_bridge::status::LinkTracker;
use tandem_ipc_types::{Ipc, LinkStatusMsg, Services, Topic, LAYOUT_VERSION};
use zenoh::qos::CongestionControl;
use zenoh::sample::{Locality, SampleKind};
use zenoh::Wait;

/// Command-line arguments.
#[derive(Debug, Parser)]
#[command(name = "tandem-bridge", version, about)]
struct Args {
    /// This host's role: `xr` (tandem-xr, tandem-viz) or `robot` (hierarchy, hull, planner, sim).
    #[arg(long)]
    role: String,
    /// Service prefix of the session (the same on both hosts).
    #[arg(long, default_value = "tandem")]
    prefix: String,
    /// The robot host: the one address to listen on, `tls/ADDRESS:PORT`.
    #[arg(long)]
    listen: Option<String>,
    /// The xr host: the robot host's endpoint, `tls/ADDRESS:PORT`.
    #[arg(long)]
    connect: Option<String>,
    /// The certificate authority both hosts trust (PEM; tools/dev-certs.sh makes one).
    #[arg(long)]
    ca: PathBuf,
    /// This host's certificate, signed by the CA (PEM).
    #[arg(long)]
    cert: PathBuf,
    /// This host's private key (PEM).
    #[arg(long)]
    key: PathBuf,
    /// Services this host sends, comma-separated (default: the role's, docs/bridge.md).
    #[arg(long)]
    send: Option<String>,
    /// Services this host receives, comma-separated (default: what the other role sends).
    #[arg(long)]
    receive: Option<String>,
    /// Also publish each plan's UR5 trajectories to ROS 2 (rmw_zenoh) through this zenoh
    /// endpoint, e.g. the ROS host's router `tcp/127.0.0.1:7447` (docs/ros2.md); the host
    /// whose bridge sends `planner/plan` (the robot's) does it.
    #[arg(long)]
    ros2_connect: Option<String>,
    /// The ROS 2 domain.
    #[arg(long, default_value_t = 0)]
    ros2_domain: u32,
    /// The ROS 2 topic of the trajectories.
    #[arg(long, default_value = tandem_bridge::ros2::DEFAULT_TOPIC)]
    ros2_topic: String,
    /// Check the settings and the certificate files, say what the bridge would do, and exit
    /// (0: they are good; `tandem up --role` runs this before it starts anything).
    #[arg(long)]
    check_config: bool,
}

/// The plan's trajectories on ROS 2: a zenoh session of its own, connected to the ROS side.
struct Ros2Out {
    session: zenoh::Session,
    key: String,
    gid: [u8; 16],
    sequence_number: i64,
}

impl Ros2Out {
    fn open(endpoint: &str, domain: u32, topic: &str) -> anyhow::Result<Ros2Out> {
        let key = tandem_bridge::ros2::key_expr(domain, topic)?;
        let config = serde_json::json!({
            "mode": "peer",
            "listen": { "endpoints": [] },
            "connect": { "endpoints": [endpoint], "timeout_ms": -1, "exit_on_failure": false,
                         "retry": { "period_init_ms": 100, "period_max_ms": 1000, "period_increase_factor": 2.0 } },
            "scouting": { "multicast": { "enabled": false }, "gossip": { "enabled": false } },
            "adminspace": { "enabled": false }
        });
        let config = zenoh::Config::from_json5(&config.to_string()).map_err(|e| anyhow::anyhow!("the ROS 2 zenoh configuration: {e}"))?;
        let session = zenoh::open(config).wait().map_err(|e| anyhow::anyhow!("connecting to ROS 2 at {endpoint}: {e}"))?;
        let gid = session.zid().to_le_bytes();
        tracing::info!(%endpoint, %key, "publishing the plans' trajectories to ROS 2");
        Ok(Ros2Out { session, key, gid, sequence_number: 0 })
    }

    /// Publishes every trajectory of a plan sample (its encoded body).
    fn publish(&mut self, body: &[u8]) -> anyhow::Result<()> {
        use tandem_bridge::codec::{get_slice, Reader, Wire};
        let mut r = Reader::new(body);
        let header = tandem_ipc_types::PlanHeader::get(&mut r)?;
        let json: Vec<u8> = get_slice(&mut r, 1)?;
        let payload: serde_json::Value = match serde_json::from_slice(&json) {
            Ok(v) => v,
            Err(e) => {
                tracing::warn!(spec_seq = header.spec_seq, "a plan that is not JSON is not sent to ROS 2: {e}");
                return Ok(());
            }
        };
        let trajectories = match tandem_bridge::ros2::trajectories(&payload) {
            Ok(t) => t,
            Err(e) => {
                tracing::warn!(spec_seq = header.spec_seq, "not sent to ROS 2: {e}");
                return Ok(());
            }
        };
        for t in &trajectories {
            self.sequence_number += 1;
            let now_ns = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_nanos() as i64).unwrap_or(0);
            let attachment = tandem_bridge::ros2::attachment(self.sequence_number, now_ns, self.gid);
            self.session
                .put(&self.key, tandem_bridge::ros2::to_cdr(t))
                .attachment(attachment)
                .congestion_control(CongestionControl::Block)
                .wait()
                .map_err(|e| anyhow::anyhow!("publishing a trajectory to ROS 2: {e}"))?;
        }
        tracing::info!(spec_seq = header.spec_seq, trajectories = trajectories.len(), "plan sent to ROS 2 as JointTrajectory messages");
        Ok(())
    }
}

/// Zenoh's TLS listener logs a refused handshake (a peer without a certificate of this
/// session's CA) as a bare warning of its own; this layer says in Tandem's words what it was.
struct RefusalLog;

/// The `message` field of an event.
struct Message(String);

impl tracing::field::Visit for Message {
    fn record_debug(&mut self, field: &tracing::field::Field, value: &dyn std::fmt::Debug) {
        if field.name() == "message" {
            self.0 = format!("{value:?}");
        }
    }
}

impl<S: tracing::Subscriber> tracing_subscriber::Layer<S> for RefusalLog {
    fn on_event(&self, event: &tracing::Event<'_>, _ctx: tracing_subscriber::layer::Context<'_, S>) {
        let meta = event.metadata();
        if *meta.level() == tracing::Level::WARN && meta.target().starts_with("zenoh_link_tls") {
            let mut m = Message(String::new());
            event.record(&mut m);
            // zenoh appends a hint about open file limits to every accept error
            let reason = m.0.split(". Hint:").next().unwrap_or_default().to_string();
            tracing::warn!(%reason, "refused a peer on the TLS link: it did not present a certificate of this session's CA (or the handshake failed)");
        }
    }
}

fn init_tracing() {
    use std::io::IsTerminal;
    use tracing_subscriber::layer::SubscriberExt;
    use tracing_subscriber::util::SubscriberInitExt;
    let filter = tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    let ansi = std::io::stderr().is_terminal() && std::env::var_os("NO_COLOR").is_none();
    let fmt = tracing_subscriber::fmt::layer().with_ansi(ansi).with_writer(std::io::stderr);
    // an already installed subscriber keeps working; nothing to report
    let _ = tracing_subscriber::registry().with(filter).with(fmt).with(RefusalLog).try_init();
}

fn check_files(cfg: &BridgeConfig) -> anyhow::Result<()> {
    for (what, path) in [("--ca", &cfg.tls.ca), ("--cert", &cfg.tls.cert), ("--key", &cfg.tls.key)] {
        std::fs::File::open(path).with_context(|| format!("{what} {}: cannot read it", path.display()))?;
    }
    Ok(())
}

fn open_session(cfg: &BridgeConfig) -> anyhow::Result<zenoh::Session> {
    let text = zenoh_config_json(cfg).to_string();
    let config = zenoh::Config::from_json5(&text).map_err(|e| anyhow::anyhow!("the zenoh configuration: {e}"))?;
    let what = match (&cfg.listen, &cfg.connect) {
        (Some(l), _) => format!("listening on {}", l.locator()),
        (None, Some(c)) => format!("connecting to {}", c.locator()),
        (None, None) => "with no endpoint".to_string(),
    };
    zenoh::open(config).wait().map_err(|e| anyhow::anyhow!("cannot open the zenoh session {what}: {e}"))
}

/// Watches the other host's bridge come and go; sets `joined` when it appears, and tells
/// `link` each change.
fn watch_peer(session: &zenoh::Session, cfg: &BridgeConfig, joined: Arc<AtomicBool>, link: Arc<Mutex<LinkTracker>>) -> anyhow::Result<()> {
    let other = cfg.role.other();
    let key = liveliness_key(&cfg.prefix, other);
    session
        .liveliness()
        .declare_subscriber(&key)
        .history(true)
        .callback(move |sample| {
            let up = sample.kind() == SampleKind::Put;
            link.lock().unwrap_or_else(|e| e.into_inner()).set(up, Instant::now());
            if up {
                tracing::info!(peer = other.as_str(), "the {} host's bridge is connected", other.as_str());
                joined.store(true, Ordering::SeqCst);
            } else {
                tracing::warn!(
                    peer = other.as_str(),
                    "the link to the {} host is down: what it last sent stays published here; waiting for it to come back",
                    other.as_str()
                );
            }
        })
        .background()
        .wait()
        .map_err(|e| anyhow::anyhow!("watching {key}: {e}"))?;
    Ok(())
}

/// The zenoh → iceoryx2 direction, on its own thread with its own iceoryx2 node.
/// Says `ready` once its subscriber is declared: the liveliness token that makes the peer send
/// its latches is declared after it, so that zenoh (which keeps a session's declarations in
/// order) routes them here.
fn receive_loop(
    session: zenoh::Session,
    cfg: BridgeConfig,
    stop: Arc<AtomicBool>,
    ready: std::sync::mpsc::Sender<()>,
) -> anyhow::Result<()> {
    let services = Services::new(&cfg.prefix)?;
    let node = tandem_ipc_types::node::create_node()?;
    let writers: BTreeMap<Topic, Box<dyn LocalWriter>> =
        cfg.receives.iter().map(|t| Ok((*t, open_writer(&node, &services, *t)?))).collect::<anyhow::Result<_>>()?;
    let subscriber = session
        .declare_subscriber(topics_key(&cfg.prefix))
        .allowed_origin(Locality::Remote)
        .with(zenoh::handlers::FifoChannel::new(4096))
        .wait()
        .map_err(|e| anyhow::anyhow!("subscribing to the peer's services: {e}"))?;
    // the main thread waits for this (or for this thread's end, an error)
    let _ = ready.send(());
    let mut refreshed = Instant::now();
    let mut delivered = 0u64;
    let mut refused = 0u64;
    while !stop.load(Ordering::SeqCst) {
        let next = subscriber.recv_timeout(Duration::from_millis(100)).map_err(|e| anyhow::anyhow!("receiving from zenoh: {e}"))?;
        if let Some(sample) = next {
            match deliver(&cfg, &writers, &sample) {
                Ok(true) => delivered += 1,
                Ok(false) => refused += 1,
                Err(e) => return Err(e),
            }
        }
        if refreshed.elapsed() >= Duration::from_millis(100) {
            for w in writers.values() {
                w.refresh()?;
            }
            refreshed = Instant::now();
        }
    }
    tracing::info!(delivered, refused, "messages from the peer");
    Ok(())
}

/// Publishes one sample locally. `Ok(false)`: refused (logged, dropped); an error: local.
fn deliver(cfg: &BridgeConfig, writers: &BTreeMap<Topic, Box<dyn LocalWriter>>, sample: &zenoh::sample::Sample) -> anyhow::Result<bool> {
    let key = sample.key_expr().as_str();
    let Some((topic, writer)) = key_topic(&cfg.prefix, key).and_then(|t| writers.get(&t).map(|w| (t, w))) else {
        tracing::warn!(key, "refused a message on a service this host does not receive (check both hosts' --send/--receive)");
        return Ok(false);
    };
    let bytes = sample.payload().to_bytes();
    let body = match open(&bytes, LAYOUT_VERSION, &topic_types(topic), topic.suffix()) {
        Ok(body) => body,
        Err(e) => {
            tracing::warn!(service = topic.suffix(), "refused a message from the peer: {e}");
            return Ok(false);
        }
    };
    match writer.deliver(body) {
        Ok(()) => {
            tracing::debug!(service = topic.suffix(), bytes = bytes.len(), "delivered");
            Ok(true)
        }
        Err(LocalError::Codec(e)) => {
            tracing::warn!(service = topic.suffix(), "refused a message from the peer that does not decode: {e}");
            Ok(false)
        }
        Err(e) => Err(e).with_context(|| format!("publishing {} locally", topic.suffix())),
    }
}

/// The iceoryx2 → zenoh direction, on the main thread, until a signal or a failure.
fn send_loop(
    session: &zenoh::Session,
    cfg: &BridgeConfig,
    joined: &AtomicBool,
    link: &Mutex<LinkTracker>,
    receiver: &std::thread::JoinHandle<anyhow::Result<()>>,
    mut ros2: Option<Ros2Out>,
) -> anyhow::Result<()> {
    let services = Services::new(&cfg.prefix)?;
    let node = tandem_ipc_types::node::create_node()?;
    let mut readers = Vec::new();
    for t in &cfg.sends {
        let reader = open_reader(&node, &services, *t)?;
        let publisher = session
            .declare_publisher(topic_key(&cfg.prefix, *t))
            .congestion_control(CongestionControl::Block)
            .express(matches!(t, Topic::Frames | Topic::Acks))
            .allowed_destination(Locality::Remote)
            .wait()
            .map_err(|e| anyhow::anyhow!("publishing {}: {e}", t.suffix()))?;
        readers.push((reader, publisher, topic_types(*t)));
    }
    let link_outlet = tandem_ipc_types::port::fixed_outlet::<LinkStatusMsg>(&node, &services, Topic::Link)?;
    let waitset = WaitSetBuilder::new().create::<Ipc>().context("creating the wait set")?;
    let mut guards = Vec::new();
    for (r, _, _) in &readers {
        guards.push(waitset.attach_notification(r.listener()).context("attaching")?);
    }
    let tick = waitset.attach_interval(Duration::from_millis(100)).context("attaching")?;
    // every port is open: what a local process publishes from now on reaches the peer
    let sends: Vec<&str> = cfg.sends.iter().map(|t| t.suffix()).collect();
    let receives: Vec<&str> = cfg.receives.iter().map(|t| t.suffix()).collect();
    let endpoint = cfg.listen.as_ref().or(cfg.connect.as_ref()).map(|e| e.locator()).unwrap_or_default();
    tracing::info!(role = cfg.role.as_str(), %endpoint, ?sends, ?receives, zid = %session.zid(), "bridge ready");
    let mut latches = Latches::default();
    let mut sent = 0u64;
    let step = |id: WaitSetAttachmentId<Ipc>| -> anyhow::Result<()> {
        for (r, publisher, types) in readers.iter() {
            r.listener().try_wait(|_| {}).map_err(|e| anyhow::anyhow!("reading wake-ups: {e:?}"))?;
            while let Some(body) = r.next_body()? {
                if let (Topic::Plan, Some(out)) = (r.topic(), ros2.as_mut()) {
                    out.publish(&body)?;
                }
                let message = seal(LAYOUT_VERSION, types, &body);
                latches.keep(r.topic(), &message);
                tracing::debug!(service = r.topic().suffix(), bytes = message.len(), "sent");
                publisher.put(message).wait().map_err(|e| anyhow::anyhow!("sending {}: {e}", r.topic().suffix()))?;
                sent += 1;
            }
        }
        if id.has_event_from(&tick) {
            if receiver.is_finished() {
                anyhow::bail!("the receiving thread stopped");
            }
            link_outlet.refresh()?;
            let status = link.lock().unwrap_or_else(|e| e.into_inner()).due(Instant::now());
            if let Some(status) = status {
                link_outlet.send_value(status)?;
            }
            if joined.swap(false, Ordering::SeqCst) && !latches.is_empty() {
                tracing::info!(messages = latches.len(), "sending the peer the latest of each service again");
                for (topic, message) in latches.all() {
                    if let Some((_, p, _)) = readers.iter().find(|(r, _, _)| r.topic() == topic) {
                        p.put(message.to_vec()).wait().map_err(|e| anyhow::anyhow!("sending {}: {e}", topic.suffix()))?;
                    }
                }
            }
        }
        Ok(())
    };
    tandem_ipc_types::runtime::run_wait_set(&waitset, step)?;
    drop(guards);
    tracing::info!(sent, "messages to the peer");
    Ok(())
}

fn main() -> anyhow::Result<()> {
    init_tracing();
    let args = Args::parse();
    let raw = RawConfig {
        role: args.role.clone(),
        prefix: args.prefix.clone(),
        listen: args.listen.clone(),
        connect: args.connect.clone(),
        ca: args.ca.clone(),
        cert: args.cert.clone(),
        key: args.key.clone(),
        sends: args.send.clone(),
        receives: args.receive.clone(),
    };
    let cfg = BridgeConfig::check(&raw)?;
    Services::new(&cfg.prefix)?;
    check_files(&cfg)?;
    if args.ros2_connect.is_some() && !cfg.sends.contains(&Topic::Plan) {
        anyhow::bail!("--ros2-connect: this host does not send planner/plan, so it has no plans to publish (give it to the robot host's bridge)");
    }
    tandem_bridge::ros2::key_expr(args.ros2_domain, &args.ros2_topic)?;
    if args.check_config {
        let endpoint = cfg.listen.as_ref().map(|e| format!("listens on {}", e.locator()));
        let endpoint = endpoint.or(cfg.connect.as_ref().map(|e| format!("connects to {}", e.locator()))).unwrap_or_default();
        let names = |ts: &[Topic]| ts.iter().map(|t| t.suffix()).collect::<Vec<_>>().join(", ");
        println!("tandem-bridge: configuration ok: the {} host {endpoint}; sends {}; receives {}", cfg.role.as_str(), names(&cfg.sends), names(&cfg.receives));
        return Ok(());
    }
    let session = open_session(&cfg)?;
    let stop = Arc::new(AtomicBool::new(false));
    let (ready_tx, ready_rx) = std::sync::mpsc::channel();
    let receiver = {
        let (session, cfg, stop) = (session.clone(), cfg.clone(), stop.clone());
        std::thread::Builder::new().name("zenoh-to-iceoryx2".into()).spawn(move || receive_loop(session, cfg, stop, ready_tx))?
    };
    if ready_rx.recv().is_err() {
        // the thread ended before it was ready: its error says why
        receiver.join().map_err(|_| anyhow::anyhow!("the receiving thread panicked"))??;
        anyhow::bail!("the receiving thread stopped before it was ready");
    }
    let _token = session
        .liveliness()
        .declare_token(liveliness_key(&cfg.prefix, cfg.role))
        .wait()
        .map_err(|e| anyhow::anyhow!("declaring this bridge's liveliness: {e}"))?;
    let joined = Arc::new(AtomicBool::new(false));
    let link = Arc::new(Mutex::new(LinkTracker::new(cfg.role.other(), Instant::now())));
    watch_peer(&session, &cfg, joined.clone(), link.clone())?;
    let ros2 = match &args.ros2_connect {
        Some(endpoint) => Some(Ros2Out::open(endpoint, args.ros2_domain, &args.ros2_topic)?),
        None => None,
    };
    let result = send_loop(&session, &cfg, &joined, &link, &receiver, ros2);
    stop.store(true, Ordering::SeqCst);
    let received = receiver.join().map_err(|_| anyhow::anyhow!("the receiving thread panicked"))?;
    if let Err(e) = session.close().wait() {
        tracing::warn!("closing the zenoh session: {e}");
    }
    // the receiving thread's own error says more than the sending side's "it stopped"
    received?;
    result
}
