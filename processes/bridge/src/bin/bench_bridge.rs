//! `tandem-bridge-bench`: the two ends of the bridge's latency benchmark (tests/latency.rs runs
//! them on two hosts, docs/benchmarks.md has the figures).
//!
//! - `ack-echo --prefix P`: the robot side; answers every frame on `P/xr/frames` at once with an
//!   acknowledgement of the same index on `P/hierarchy/acks` (no journal: the bridge's share
//!   of the lockstep round trip alone).
//! - `frames --prefix P --count N`: the xr side; sends one frame at a time and waits (blocking on
//!   its wait set, as tandem-xr does once its brief poll is over) for its acknowledgement;
//!   prints the send → acknowledgement times.
//! - `tcp-echo --listen ADDR` / `tcp-ping --connect ADDR --count N`: the link's own round trip,
//!   a TCP echo (TCP_NODELAY) of messages of a frame's size on the link.

use std::io::{Read, Write};
use std::time::{Duration, Instant};

use anyhow::Context;
use clap::Parser;
use iceoryx2::prelude::*;
use tandem_ipc_types::port::{fixed_inlet, fixed_outlet};
use tandem_ipc_types::{frame_kind, EditAckMsg, FrameMsg, Ipc, Services, Topic, LAYOUT_VERSION};

/// Bytes of one TCP echo message: about a frame on the link (tandem_bridge::codec).
const TCP_MESSAGE_BYTES: usize = 1400;

#[derive(Debug, Parser)]
#[command(name = "tandem-bridge-bench", version, about)]
enum Mode {
    /// Answer every frame with its acknowledgement.
    AckEcho {
        #[arg(long)]
        prefix: String,
    },
    /// Send frames one at a time and time their acknowledgements.
    Frames {
        #[arg(long)]
        prefix: String,
        #[arg(long)]
        count: usize,
    },
    /// Echo TCP messages.
    TcpEcho {
        #[arg(long)]
        listen: String,
    },
    /// Time TCP echoes.
    TcpPing {
        #[arg(long)]
        connect: String,
        #[arg(long)]
        count: usize,
    },
}

fn report(what: &str, mut us: Vec<f64>) {
    us.sort_by(f64::total_cmp);
    let at = |q: f64| us[((us.len() as f64 * q) as usize).min(us.len() - 1)];
    println!("result {what} n={} p50_us={:.1} p99_us={:.1} max_us={:.1}", us.len(), at(0.5), at(0.99), at(1.0));
}

fn ack_echo(prefix: &str) -> anyhow::Result<()> {
    let services = Services::new(prefix)?;
    let node = tandem_ipc_types::node::create_node()?;
    let frames = fixed_inlet::<FrameMsg>(&node, &services, Topic::Frames)?;
    let acks = fixed_outlet::<EditAckMsg>(&node, &services, Topic::Acks)?;
    let waitset = WaitSetBuilder::new().create::<Ipc>().context("wait set")?;
    let _g = waitset.attach_notification(&frames.listener).context("attaching")?;
    let tick = waitset.attach_interval(Duration::from_millis(100)).context("attaching")?;
    println!("ready");
    tandem_ipc_types::runtime::run_wait_set(&waitset, |id| -> anyhow::Result<()> {
        frames.drain_wakeups()?;
        while let Some(f) = frames.subscriber.receive().context("receiving")? {
            let ack = EditAckMsg { layout_version: LAYOUT_VERSION, frame_index: f.frame_index, ..EditAckMsg::default() };
            acks.send_value(ack)?;
        }
        if id.has_event_from(&tick) {
            acks.refresh()?;
        }
        Ok(())
    })?;
    Ok(())
}

fn frames(prefix: &str, count: usize) -> anyhow::Result<()> {
    let services = Services::new(prefix)?;
    let node = tandem_ipc_types::node::create_node()?;
    let frames = fixed_outlet::<FrameMsg>(&node, &services, Topic::Frames)?;
    let acks = fixed_inlet::<EditAckMsg>(&node, &services, Topic::Acks)?;
    let waitset = WaitSetBuilder::new().create::<Ipc>().context("wait set")?;
    let _g = waitset.attach_notification(&acks.listener).context("attaching")?;
    // one frame until its acknowledgement: waits up to `limit`, true if it came
    let exchange = |index: u64, limit: Duration| -> anyhow::Result<bool> {
        let msg = FrameMsg { layout_version: LAYOUT_VERSION, kind: frame_kind::FRAME, frame_index: index, ..FrameMsg::default() };
        frames.send_value(msg)?;
        let deadline = Instant::now() + limit;
        while Instant::now() < deadline {
            while let Some(a) = acks.subscriber.receive().context("receiving")? {
                if a.frame_index == index {
                    return Ok(true);
                }
            }
            let left = deadline.saturating_duration_since(Instant::now());
            waitset.wait_and_process_once_with_timeout(|_| CallbackProgression::Stop, left).context("waiting")?;
            acks.drain_wakeups()?;
        }
        Ok(false)
    };
    // the path is up once a probe comes back (the bridges connect, the services match)
    let mut index = 0u64;
    let start = Instant::now();
    loop {
        index += 1;
        frames.refresh()?;
        if exchange(index, Duration::from_millis(200))? {
            break;
        }
        anyhow::ensure!(start.elapsed() < Duration::from_secs(120), "no acknowledgement came back in 120 s");
    }
    // warm-up, then the measured frames
    for _ in 0..50 {
        index += 1;
        anyhow::ensure!(exchange(index, Duration::from_secs(10))?, "frame {index} was not acknowledged within 10 s");
    }
    let mut us = Vec::with_capacity(count);
    for _ in 0..count {
        index += 1;
        let t0 = Instant::now();
        anyhow::ensure!(exchange(index, Duration::from_secs(10))?, "frame {index} was not acknowledged within 10 s");
        us.push(t0.elapsed().as_secs_f64() * 1e6);
    }
    report("frame_to_ack", us);
    Ok(())
}

fn tcp_echo(listen: &str) -> anyhow::Result<()> {
    let listener = std::net::TcpListener::bind(listen).with_context(|| format!("listening on {listen}"))?;
    println!("ready");
    for stream in listener.incoming() {
        let mut s = stream?;
        s.set_nodelay(true)?;
        std::thread::spawn(move || {
            let mut buf = [0u8; TCP_MESSAGE_BYTES];
            while s.read_exact(&mut buf).is_ok() && s.write_all(&buf).is_ok() {}
        });
    }
    Ok(())
}

fn tcp_ping(connect: &str, count: usize) -> anyhow::Result<()> {
    let mut s = std::net::TcpStream::connect(connect).with_context(|| format!("connecting to {connect}"))?;
    s.set_nodelay(true)?;
    let out = [7u8; TCP_MESSAGE_BYTES];
    let mut back = [0u8; TCP_MESSAGE_BYTES];
    let mut us = Vec::with_capacity(count);
    for i in 0..count + 50 {
        let t0 = Instant::now();
        s.write_all(&out)?;
        s.read_exact(&mut back)?;
        anyhow::ensure!(back == out, "the echo differs");
        if i >= 50 {
            us.push(t0.elapsed().as_secs_f64() * 1e6);
        }
    }
    report("tcp_echo", us);
    Ok(())
}

fn main() -> anyhow::Result<()> {
    match Mode::parse() {
        Mode::AckEcho { prefix } => ack_echo(&prefix),
        Mode::Frames { prefix, count } => frames(&prefix, count),
        Mode::TcpEcho { listen } => tcp_echo(&listen),
        Mode::TcpPing { connect, count } => tcp_ping(&connect, count),
    }
}
