//! `tandem-link-proxy`: a Toxiproxy-style TCP proxy for the bridge's fault tests, built on
//! `noxious` (a Rust port of Shopify's Toxiproxy): its proxy runner and its latency toxic do the
//! work; this only starts them and takes commands on stdin.
//!
//! `--latency-ms L --jitter-ms J` adds L ± J ms to each direction (noxious' latency toxic,
//! seeded). Commands, one a line: `cut MS` disables the proxy (every connection through it is
//! closed and nothing is accepted) for MS milliseconds, then enables it again and prints
//! `restored`. Prints `ready LISTEN` once listening; exits when stdin closes.

use std::io::BufRead;
use std::time::Duration;

use anyhow::Context;
use clap::Parser;
use noxious::proxy::{ProxyConfig, ProxyRunner, Runner, Toxics};
use noxious::signal::{Close, Stop, Stopper};
use noxious::socket::TcpListener;
use noxious::toxic::{StreamDirection, Toxic, ToxicKind};

/// Command-line arguments.
#[derive(Debug, Parser)]
#[command(name = "tandem-link-proxy", version, about)]
struct Args {
    /// Address to listen on (`HOST:PORT`).
    #[arg(long)]
    listen: String,
    /// Address to forward to (`HOST:PORT`).
    #[arg(long)]
    upstream: String,
    /// Latency added to each direction, in milliseconds.
    #[arg(long, default_value_t = 0)]
    latency_ms: u64,
    /// Jitter around the latency, in milliseconds (uniform, ± this).
    #[arg(long, default_value_t = 0)]
    jitter_ms: u64,
    /// Seed of the jitter.
    #[arg(long, default_value_t = 23)]
    seed: u64,
}

fn toxics(args: &Args) -> Toxics {
    if args.latency_ms == 0 && args.jitter_ms == 0 {
        return Toxics::empty();
    }
    let latency = |direction| Toxic {
        kind: ToxicKind::Latency { latency: args.latency_ms, jitter: args.jitter_ms },
        name: format!("latency-{direction:?}"),
        toxicity: 1.0,
        direction,
    };
    Toxics { upstream: vec![latency(StreamDirection::Upstream)], downstream: vec![latency(StreamDirection::Downstream)] }
}

/// Starts the proxy; the stopper disables it (closing every connection).
async fn start(args: &Args) -> anyhow::Result<(Stopper, tokio::task::JoinHandle<std::io::Result<()>>)> {
    let config = ProxyConfig {
        name: "bridge".into(),
        listen: args.listen.clone(),
        upstream: args.upstream.clone(),
        enabled: true,
        rand_seed: Some(args.seed),
    };
    let (listener, info) = ProxyRunner::initialize_proxy::<TcpListener>(config, toxics(args))
        .await
        .with_context(|| format!("listening on {}", args.listen))?;
    let (stop, stopper) = Stop::new();
    let (_close, closer) = Close::new();
    // toxics are fixed for the run: nobody sends events
    let (events_tx, events_rx) = bmrng::channel(1);
    let handle = tokio::spawn(async move {
        let _keep = events_tx;
        ProxyRunner::run_proxy(listener, info, events_rx, stop, closer).await
    });
    Ok((stopper, handle))
}

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    let runtime = tokio::runtime::Builder::new_current_thread().enable_all().build().context("starting tokio")?;
    let (lines_tx, mut lines_rx) = tokio::sync::mpsc::unbounded_channel::<String>();
    std::thread::spawn(move || {
        for line in std::io::stdin().lock().lines().map_while(Result::ok) {
            if lines_tx.send(line).is_err() {
                break;
            }
        }
    });
    runtime.block_on(async {
        let (mut stopper, mut handle) = start(&args).await?;
        println!("ready {}", args.listen);
        while let Some(line) = lines_rx.recv().await {
            let words: Vec<&str> = line.split_whitespace().collect();
            match words.as_slice() {
                ["cut", ms] => {
                    let ms: u64 = ms.parse().with_context(|| format!("cut {ms:?}: milliseconds expected"))?;
                    stopper.stop();
                    handle.await.context("the proxy task")?.context("the proxy")?;
                    println!("down");
                    tokio::time::sleep(Duration::from_millis(ms)).await;
                    (stopper, handle) = start(&args).await?;
                    println!("restored");
                }
                [] => {}
                other => eprintln!("tandem-link-proxy: unknown command {other:?} (expected: cut MS)"),
            }
        }
        stopper.stop();
        let _ = handle.await;
        anyhow::Ok(())
    })
}
