//! `bench-ipc [--frames N] [--runs R] [--journal-dir DIR] [--poll-us US] [--smoke]`: controller frame → edit
//! acknowledgement and controller frame → hull set received, p50/p99/max, over iceoryx2 (the
//! real tandem-hierarchy and tandem-hull processes) and over Unix-domain sockets carrying JSON
//! lines (the same hierarchy and hull cores in two processes: what a quick implementation would
//! do), side by side in one run.
//!
//! Like for like, each transport runs in two modes: polling (the sender polls up to
//! `--poll-us`, default 50 µs, for the answer before it blocks, and so does the hierarchy for
//! the next frame; iceoryx2 as the processes run by default, `[rates] lockstep_poll_us`; the
//! socket peer with non-blocking reads and the same `LockstepPoll` back-off), and blocking at
//! once (poll 0: iceoryx2 blocks on its listener, the socket peer in `read`). Each of the `R`
//! runs (default 5) measures the four in turn, ours and the peer alternating; the table gives
//! the median over the runs of each percentile, and the ratios socket / iceoryx2 in each mode.
//! `--smoke` (200 frames, one run, seconds) is run by the test suite.
//!
//! Three measurements per transport, N frames each, lockstep (one frame in flight):
//! - `ack, no edit`: frames whose grammar issued no command (the common case: most frames
//!   edit nothing). The hierarchy journals the frame (buffered) and acknowledges it.
//! - `ack, edit`: frames with one command (move group 1): the hierarchy applies it, writes the
//!   event and the frame and fsyncs before the acknowledgement. The journal is on DIR
//!   (default /dev/shm, tmpfs), so fsync costs almost nothing; on a disk it adds 0.3–4 ms here.
//! - `hull set`: for the same edit frames, the time until the hull set of the new state has
//!   arrived (hierarchy → state → hull process → hull set).

use std::io::{BufRead, BufReader, Write};
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::{Path, PathBuf};
use std::process::{Child, Command as Proc, Stdio};
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use glam::DVec3;
use serde::{Deserialize, Serialize};
use tandem_hierarchy::HierarchyCore;
use tandem_hull::process::StateHulls;
use tandem_hull::GroupPadding;
use tandem_ipc_types::port::{fixed_inlet, fixed_outlet, json_outlet, slice_inlet};
use tandem_ipc_types::{
    command_to_wire, frame_kind, frame_to_wire, EditAckMsg, FrameMsg, HullItem, HullSetHeader, Services, SessionHeader,
    SessionSpec, StateHeader, StateItem, Topic, LAYOUT_VERSION,
};
use tandem_journal::{Command, ControllerFrame, GroupId, Pose, Scene, State};

const WAIT: Duration = Duration::from_secs(30);

fn scene() -> Result<Scene> {
    Ok(tandem_journal::scene::load_bundled_scene("fixture")?)
}

fn spec(scene: &Scene) -> Result<SessionSpec> {
    Ok(SessionSpec { scene_json: scene.to_canonical_json()?, frame_schema: None, extra_metadata: Default::default() })
}

/// Frame `i`'s commands: frame 1 groups the first object, then phase A frames have none and
/// phase B frames move group 1 back and forth by a millimetre.
fn commands(scene: &Scene, i: u64, n: u64) -> Vec<Command> {
    if i == 1 {
        vec![Command::CreateGroup { objects: vec![scene.objects[0].name.clone()] }]
    } else if i <= 1 + n {
        vec![]
    } else {
        let x = if i.is_multiple_of(2) { 0.001 } else { 0.0 };
        vec![Command::SetGroupPose { group: GroupId(1), pose: Pose::from_translation(DVec3::new(x, 0.0, 0.0)) }]
    }
}

fn frame_msg(i: u64, commands: &[Command]) -> Result<FrameMsg> {
    let mut m = FrameMsg { layout_version: LAYOUT_VERSION, kind: frame_kind::FRAME, frame_index: i, command_count: commands.len() as u32, ..FrameMsg::default() };
    m.frame.time_ns = i * 11_111_111;
    for (k, c) in commands.iter().enumerate() {
        m.commands[k] = command_to_wire(c)?;
    }
    Ok(m)
}

#[derive(Debug, Default)]
struct Samples {
    ack_plain_ns: Vec<u64>,
    ack_edit_ns: Vec<u64>,
    hull_ns: Vec<u64>,
}

fn ns(d: Duration) -> u64 {
    d.as_nanos() as u64
}

// ---------------------------------------------------------------- iceoryx2

/// What the client keeps of an acknowledgement.
struct AckSeen {
    state_seq: u64,
}

fn bench_iceoryx2(bin: &Path, dir: &Path, n: u64, poll_us: u64) -> Result<Samples> {
    let scene = scene()?;
    let prefix = format!("tandem-bench-ipc-{}-{poll_us}", std::process::id());
    let journal = dir.join(format!("iceoryx2-{poll_us}.mcap"));
    let _ = std::fs::remove_file(&journal);
    let poll = Duration::from_micros(poll_us);
    // its log (lockstep poll counts at the end) next to the journal
    let log = std::fs::File::create(dir.join(format!("hierarchy-{poll_us}.log")))?;
    let mut hierarchy = spawn(
        Proc::new(bin.join("tandem-hierarchy"))
            .args(["--prefix", &prefix, "--poll-us", &poll_us.to_string(), "--journal"])
            .arg(&journal)
            .env("RUST_LOG", "info")
            .stderr(log),
    )?;
    let mut hull = spawn(Proc::new(bin.join("tandem-hull")).args(["--prefix", &prefix]).stderr(Stdio::null()))?;
    let result = (|| -> Result<Samples> {
        let services = Services::new(&prefix)?;
        let node = tandem_ipc_types::node::create_node()?;
        let session = json_outlet::<SessionHeader>(&node, &services, Topic::Session)?;
        let frames = fixed_outlet::<FrameMsg>(&node, &services, Topic::Frames)?;
        let acks = fixed_inlet::<EditAckMsg>(&node, &services, Topic::Acks)?;
        let state = slice_inlet::<StateItem, StateHeader>(&node, &services, Topic::State)?;
        let hulls = slice_inlet::<HullItem, HullSetHeader>(&node, &services, Topic::Hulls)?;
        session.send_bytes(SessionHeader { layout_version: LAYOUT_VERSION }, &serde_json::to_vec(&spec(&scene)?)?)?;
        // the hierarchy publishes its state once it has created the journal
        let start = Instant::now();
        loop {
            session.refresh()?;
            if state.subscriber.receive()?.is_some() {
                break;
            }
            if start.elapsed() > WAIT {
                bail!("the hierarchy did not start a session");
            }
            state.listener.timed_wait(|_| {}, Duration::from_millis(50)).map_err(|e| anyhow::anyhow!("{e:?}"))?;
        }
        // the hull process has connected once it answers the first edit with a hull set
        let mut s = Samples::default();
        let mut lockstep = tandem_ipc_types::runtime::LockstepPoll::new(poll, Duration::MAX);
        let total = 1 + 2 * n;
        let mut i = 1;
        while i <= total {
            let cmds = commands(&scene, i, n);
            let mut msg = frame_msg(i, &cmds)?;
            let t0 = Instant::now();
            // as tandem-xr does: where this frame leaves from, for the hierarchy's poll
            msg.sender_cpu = tandem_ipc_types::runtime::current_cpu();
            frames.send_value(msg)?;
            let ack = loop {
                if let Some(a) = acks.subscriber.receive()? {
                    // as tandem-xr does: the fields it needs, read where the sample lies
                    let ack = a.payload();
                    lockstep.set_peer_cpu(ack.sender_cpu);
                    if ack.frame_index == i {
                        break AckSeen { state_seq: ack.state_seq };
                    }
                    continue;
                }
                if t0.elapsed() > WAIT {
                    if i == 1 {
                        // the frame may have gone out before the hierarchy listened: again
                        frames.refresh()?;
                        i = 0;
                        break AckSeen { state_seq: 0 };
                    }
                    bail!("no acknowledgement of frame {i}");
                }
                // as tandem-xr does: poll briefly for the answer (backing off when answers take
                // longer than that), then block on the wake-up
                if lockstep.wait(|| acks.subscriber.has_samples())? {
                    continue;
                }
                acks.listener.timed_wait(|_| {}, Duration::from_millis(100)).map_err(|e| anyhow::anyhow!("{e:?}"))?;
            };
            if i == 0 {
                i = 1;
                continue;
            }
            let t_ack = t0.elapsed();
            if !cmds.is_empty() {
                loop {
                    if let Some(h) = hulls.subscriber.receive()? {
                        if h.user_header().state_seq == ack.state_seq {
                            break;
                        }
                        continue;
                    }
                    if t0.elapsed() > WAIT {
                        bail!("no hull set for frame {i} (seq {})", ack.state_seq);
                    }
                    hulls.listener.timed_wait(|_| {}, Duration::from_millis(100)).map_err(|e| anyhow::anyhow!("{e:?}"))?;
                }
            }
            let t_hull = t0.elapsed();
            if i == 1 + n || i == total {
                let p = lockstep.stats();
                eprintln!("    client's lockstep polls after frame {i}: answered {}, ran out {}, skipped {}, peer on the same CPU {} (moved off it {})", p.answered, p.ran_out, p.skipped, p.shared_cpu, p.moved);
            }
            if i > 1 && i <= 1 + n {
                s.ack_plain_ns.push(ns(t_ack));
            } else if i > 1 + n {
                s.ack_edit_ns.push(ns(t_ack));
                s.hull_ns.push(ns(t_hull));
            }
            i += 1;
        }
        Ok(s)
    })();
    stop(&mut hierarchy);
    stop(&mut hull);
    let log = std::fs::read_to_string(dir.join(format!("hierarchy-{poll_us}.log"))).unwrap_or_default();
    for line in log.lines().filter(|l| l.contains("lockstep polls")) {
        eprintln!("    tandem-hierarchy: {}", line.trim());
    }
    result
}

/// Starts a peer with no input and no output (stderr where the command already sends it).
fn spawn(cmd: &mut Proc) -> Result<Child> {
    cmd.stdin(Stdio::null()).stdout(Stdio::null()).spawn().context("starting a peer process")
}

fn stop(child: &mut Child) {
    let _ = nix::sys::signal::kill(nix::unistd::Pid::from_raw(child.id() as i32), nix::sys::signal::Signal::SIGTERM);
    let _ = child.wait();
}

// ---------------------------------------------------------------- Unix-domain sockets + JSON

#[derive(Debug, Serialize, Deserialize)]
struct JsonFrame {
    frame_index: u64,
    /// The controller frame (the hierarchy records it, as it records the binary one).
    frame: ControllerFrame,
    commands: Vec<Command>,
    /// Where the frame left from (as `FrameMsg::sender_cpu`), for the peer's poll.
    sender_cpu: u32,
}

#[derive(Debug, Serialize, Deserialize)]
struct JsonResult {
    accepted: bool,
    seq: u64,
    reason: String,
}

#[derive(Debug, Serialize, Deserialize)]
struct JsonAck {
    frame_index: u64,
    state_seq: u64,
    state_hash: String,
    results: Vec<JsonResult>,
    /// Where the acknowledgement left from (as `EditAckMsg::sender_cpu`).
    sender_cpu: u32,
}

#[derive(Debug, Serialize, Deserialize)]
struct JsonGroupHull {
    group: u32,
    version: u64,
    vertices_m: Vec<[f64; 3]>,
    triangles: Vec<[u32; 3]>,
}

#[derive(Debug, Serialize, Deserialize)]
struct JsonHullSet {
    state_seq: u64,
    groups: Vec<JsonGroupHull>,
}

fn connect(path: &Path) -> Result<UnixStream> {
    let start = Instant::now();
    loop {
        match UnixStream::connect(path) {
            Ok(s) => return Ok(s),
            Err(_) if start.elapsed() < WAIT => std::thread::sleep(Duration::from_millis(20)),
            Err(e) => return Err(e).with_context(|| format!("connecting to {}", path.display())),
        }
    }
}

fn line(r: &mut impl BufRead, buf: &mut String) -> Result<bool> {
    buf.clear();
    Ok(r.read_line(buf)? > 0)
}

/// Reads JSON lines from a Unix socket and waits for the next one as the iceoryx2 side waits
/// for its sample: with a poll budget, non-blocking reads are polled first under the same
/// [`LockstepPoll`](tandem_ipc_types::runtime::LockstepPoll) (spin, then yield, backing off
/// from a peer that does not answer in time, yielding at once when the peer shares this CPU),
/// and the read blocks only when the poll runs out; without one it blocks at once.
struct LineReader {
    stream: UnixStream,
    buf: Vec<u8>,
    start: usize,
    eof: bool,
    poll: Option<tandem_ipc_types::runtime::LockstepPoll>,
}

impl LineReader {
    fn new(stream: UnixStream, poll_us: u64) -> Result<LineReader> {
        let poll = (poll_us > 0).then(|| tandem_ipc_types::runtime::LockstepPoll::new(Duration::from_micros(poll_us), Duration::MAX));
        stream.set_nonblocking(poll.is_some())?;
        Ok(LineReader { stream, buf: Vec::with_capacity(1 << 16), start: 0, eof: false, poll })
    }

    /// The peer's CPU, from its last message (for the poll).
    fn set_peer_cpu(&mut self, cpu: u32) {
        if let Some(p) = &mut self.poll {
            p.set_peer_cpu(cpu);
        }
    }

    /// One read into the buffer: whether bytes (or the end) came; `false` if none were there.
    fn fill(stream: &UnixStream, buf: &mut Vec<u8>, eof: &mut bool) -> std::io::Result<bool> {
        use std::io::Read;
        let mut chunk = [0u8; 8192];
        match (&*stream).read(&mut chunk) {
            Ok(0) => {
                *eof = true;
                Ok(true)
            }
            Ok(n) => {
                buf.extend_from_slice(&chunk[..n]);
                Ok(true)
            }
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => Ok(false),
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => Ok(false),
            Err(e) => Err(e),
        }
    }

    /// The next line into `out`; `false` at the end of the stream.
    fn read_line(&mut self, out: &mut String) -> Result<bool> {
        loop {
            if let Some(pos) = self.buf[self.start..].iter().position(|&b| b == b'\n') {
                out.clear();
                out.push_str(std::str::from_utf8(&self.buf[self.start..self.start + pos])?);
                self.start += pos + 1;
                if self.start == self.buf.len() {
                    self.buf.clear();
                    self.start = 0;
                }
                return Ok(true);
            }
            if self.eof {
                return Ok(false);
            }
            let (stream, buf, eof) = (&self.stream, &mut self.buf, &mut self.eof);
            match &mut self.poll {
                Some(p) => {
                    if !p.wait(|| Self::fill(stream, buf, eof))? {
                        // the poll ran out: block until the line comes
                        stream.set_nonblocking(false)?;
                        let r = Self::fill(stream, buf, eof);
                        stream.set_nonblocking(true)?;
                        r?;
                    }
                }
                None => {
                    Self::fill(stream, buf, eof)?;
                }
            }
        }
    }
}

/// The hierarchy peer: frames in (polled for `poll_us` first, as tandem-hierarchy does, or
/// blocking), acknowledgements out, states to the hull peer.
fn role_hierarchy(dir: &Path, poll_us: u64) -> Result<()> {
    let listener = UnixListener::bind(dir.join("hierarchy.sock"))?;
    let mut to_hull = connect(&dir.join("hull-in.sock"))?;
    let (client, _) = listener.accept()?;
    let mut reader = LineReader::new(client.try_clone()?, poll_us)?;
    let mut writer = client;
    let mut buf = String::new();
    reader.read_line(&mut buf)?;
    let spec: SessionSpec = serde_json::from_str(&buf)?;
    writeln!(to_hull, "{}", spec.scene_json)?;
    let journal = dir.join("uds.mcap");
    let _ = std::fs::remove_file(&journal);
    let mut core = HierarchyCore::new(&journal, 1);
    core.start(&spec)?;
    writeln!(writer, "{{\"ok\":true}}")?;
    while reader.read_line(&mut buf)? {
        let f: JsonFrame = serde_json::from_str(&buf)?;
        reader.set_peer_cpu(f.sender_cpu);
        let mut msg = frame_msg(f.frame_index, &f.commands)?;
        msg.frame = frame_to_wire(&f.frame);
        let Some(h) = core.handle(&msg)? else { bail!("frame {} out of sequence", f.frame_index) };
        let ack = JsonAck {
            frame_index: f.frame_index,
            state_seq: h.ack.state_seq,
            state_hash: h.ack.state_hash.as_str().unwrap_or_default().to_string(),
            results: h.ack.results[..h.ack.result_count as usize]
                .iter()
                .map(|r| JsonResult { accepted: r.accepted == 1, seq: r.seq, reason: r.reason.as_str().unwrap_or_default().to_string() })
                .collect(),
            sender_cpu: tandem_ipc_types::runtime::current_cpu(),
        };
        writeln!(writer, "{}", serde_json::to_string(&ack)?)?;
        if h.state_changed {
            if let Some(s) = core.state() {
                writeln!(to_hull, "{}", serde_json::to_string(s)?)?;
            }
        }
    }
    core.sync()?;
    Ok(())
}

/// The hull peer: states in (from the hierarchy peer), hull sets out (to the client).
fn role_hull(dir: &Path) -> Result<()> {
    let from_hierarchy = UnixListener::bind(dir.join("hull-in.sock"))?;
    let to_client = UnixListener::bind(dir.join("hull-out.sock"))?;
    let (hin, _) = from_hierarchy.accept()?;
    let (mut out, _) = to_client.accept()?;
    let mut reader = BufReader::new(hin);
    let mut buf = String::new();
    line(&mut reader, &mut buf)?;
    let scene = Scene::try_from_json(buf.trim_end())?;
    let mut hulls = StateHulls::try_new(&scene, GroupPadding::default())?;
    while line(&mut reader, &mut buf)? {
        let mut state: State = serde_json::from_str(&buf)?;
        state.rebuild_name_index();
        let set = hulls.try_update(&state)?;
        let groups = tandem_ipc_types::hullset::decode(&set.items)?
            .into_iter()
            .map(|g| JsonGroupHull { group: g.group, version: g.version, vertices_m: g.vertices_m, triangles: g.triangles })
            .collect();
        writeln!(out, "{}", serde_json::to_string(&JsonHullSet { state_seq: state.seq, groups })?)?;
    }
    Ok(())
}

fn bench_uds(dir: &Path, n: u64, poll_us: u64) -> Result<Samples> {
    let scene = scene()?;
    let sockets = dir.join("sockets");
    let _ = std::fs::remove_dir_all(&sockets);
    std::fs::create_dir_all(&sockets)?;
    let exe = std::env::current_exe()?;
    let mut hull = spawn(Proc::new(&exe).arg("--role").arg("hull").arg("--journal-dir").arg(&sockets).stderr(Stdio::null()))?;
    let mut hierarchy = spawn(
        Proc::new(&exe)
            .arg("--role")
            .arg("hierarchy")
            .arg("--journal-dir")
            .arg(&sockets)
            .args(["--poll-us", &poll_us.to_string()])
            .stderr(Stdio::null()),
    )?;
    let result = (|| -> Result<Samples> {
        let hier = connect(&sockets.join("hierarchy.sock"))?;
        let hull_out = connect(&sockets.join("hull-out.sock"))?;
        let mut to_hier = hier.try_clone()?;
        let mut acks = LineReader::new(hier, poll_us)?;
        let mut hull_sets = BufReader::new(hull_out);
        let mut buf = String::new();
        writeln!(to_hier, "{}", serde_json::to_string(&spec(&scene)?)?)?;
        acks.read_line(&mut buf)?;
        let mut s = Samples::default();
        for i in 1..=1 + 2 * n {
            let cmds = commands(&scene, i, n);
            let mut f = JsonFrame { frame_index: i, frame: ControllerFrame { time_ns: i * 11_111_111, ..ControllerFrame::default() }, commands: cmds, sender_cpu: 0 };
            let t0 = Instant::now();
            // as the iceoryx2 client: stamped and sent (here: serialised) inside the timing
            f.sender_cpu = tandem_ipc_types::runtime::current_cpu();
            writeln!(to_hier, "{}", serde_json::to_string(&f)?)?;
            if !acks.read_line(&mut buf)? {
                bail!("the hierarchy peer hung up");
            }
            let ack: JsonAck = serde_json::from_str(&buf)?;
            acks.set_peer_cpu(ack.sender_cpu);
            if ack.frame_index != i {
                bail!("acknowledgement of frame {} for frame {i}", ack.frame_index);
            }
            let t_ack = t0.elapsed();
            if !f.commands.is_empty() {
                loop {
                    if !line(&mut hull_sets, &mut buf)? {
                        bail!("the hull peer hung up");
                    }
                    let set: JsonHullSet = serde_json::from_str(&buf)?;
                    if set.state_seq == ack.state_seq {
                        break;
                    }
                }
            }
            let t_hull = t0.elapsed();
            if i > 1 && i <= 1 + n {
                s.ack_plain_ns.push(ns(t_ack));
            } else if i > 1 + n {
                s.ack_edit_ns.push(ns(t_ack));
                s.hull_ns.push(ns(t_hull));
            }
        }
        Ok(s)
    })();
    let _ = hierarchy.kill();
    let _ = hull.kill();
    let _ = hierarchy.wait();
    let _ = hull.wait();
    result
}

// ---------------------------------------------------------------- report

fn pct(v: &mut [u64]) -> (f64, f64, f64) {
    v.sort_unstable();
    if v.is_empty() {
        return (f64::NAN, f64::NAN, f64::NAN);
    }
    let at = |q: f64| v[((v.len() as f64 - 1.0) * q).round() as usize] as f64 / 1e3;
    (at(0.5), at(0.99), *v.last().unwrap_or(&0) as f64 / 1e3)
}

/// One run's samples of each of the four transports.
struct Run {
    ice_poll: Samples,
    ice_block: Samples,
    uds_poll: Samples,
    uds_block: Samples,
}

/// The median over runs of p50 and p99, and the largest max (µs).
fn over_runs(per_run: Vec<Vec<u64>>) -> (f64, f64, f64) {
    let mut p50 = Vec::new();
    let mut p99 = Vec::new();
    let mut max: f64 = 0.0;
    for mut v in per_run {
        let (a, b, c) = pct(&mut v);
        p50.push(a);
        p99.push(b);
        max = max.max(c);
    }
    let med = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    (med(&mut p50), med(&mut p99), max)
}

/// Frame → acknowledgement and frame → hull set, iceoryx2 against Unix-domain sockets.
#[derive(clap::Parser)]
struct Args {
    /// Frames per measurement.
    #[arg(long, default_value_t = 100_000)]
    frames: u64,
    /// Runs (each measures the four transports in turn).
    #[arg(long, default_value_t = 5)]
    runs: usize,
    /// Where the hierarchy's journals go.
    #[arg(long, value_name = "DIR", default_value = "/dev/shm")]
    journal_dir: PathBuf,
    /// How long the polling pair polls before it blocks (microseconds).
    #[arg(long, value_name = "MICROSECONDS", default_value_t = 50)]
    poll_us: u64,
    /// The socket peer's child processes (internal).
    #[arg(long, hide = true)]
    role: Option<String>,
    /// 200 frames, one run (seconds; the test suite runs it).
    #[arg(long)]
    smoke: bool,
    /// Only the hierarchy core, no IPC: the same frames straight into `HierarchyCore::handle`,
    /// p50 / p99 / max per tenth of each phase (a cost that grows with the journal shows).
    #[arg(long)]
    core_only: bool,
    /// Only the state's wire form: the states of `--state-journal` encoded and decoded as JSON
    /// (the form before 2026-12-21) and as `StateItem`s, alternating, `--runs` times.
    #[arg(long)]
    state_codec: bool,
    /// The journal whose states `--state-codec` measures (default: tests/journals/gear-train.mcap).
    #[arg(long, value_name = "JOURNAL")]
    state_journal: Option<PathBuf>,
}

/// One state through one codec: bytes on the wire and the encode + decode time (ns).
fn state_round_trip(scene: &Scene, state: &State, binary: bool) -> Result<(usize, u64)> {
    let t = Instant::now();
    let (bytes, back) = if binary {
        let mut items = Vec::new();
        tandem_ipc_types::statewire::encode(state, &mut items);
        let back = tandem_ipc_types::statewire::try_decode(scene, state.seq, &items)?;
        (std::mem::size_of_val(items.as_slice()), back)
    } else {
        let json = serde_json::to_vec(state)?;
        let mut back: State = serde_json::from_slice(&json)?;
        back.rebuild_name_index();
        (json.len(), back)
    };
    let ns = t.elapsed().as_nanos() as u64;
    anyhow::ensure!(back == *state, "state {} does not come back", state.seq);
    Ok((bytes, ns))
}

/// The state codecs side by side over every state of `journal` (after each event).
fn bench_state_codec(journal: &Path, runs: usize) -> Result<()> {
    let j = tandem_journal::Journal::open(journal).with_context(|| format!("opening {}", journal.display()))?;
    let states: Vec<State> = (0..=j.events().len() as u64).map(|seq| j.state_at(seq)).collect::<Result<_, _>>()?;
    let (mut json_ns, mut bin_ns, mut json_b, mut bin_b) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for _ in 0..runs {
        for s in &states {
            let (b, t) = state_round_trip(&j.scene, s, false)?;
            json_b.push(b as u64);
            json_ns.push(t);
            let (b, t) = state_round_trip(&j.scene, s, true)?;
            bin_b.push(b as u64);
            bin_ns.push(t);
        }
    }
    let median = |v: &mut Vec<u64>| {
        v.sort_unstable();
        v[v.len() / 2]
    };
    let (jt, bt, jb, bb) = (median(&mut json_ns), median(&mut bin_ns), median(&mut json_b), median(&mut bin_b));
    let (jmax, bmax) = (json_b.iter().max().copied().unwrap_or(0), bin_b.iter().max().copied().unwrap_or(0));
    println!("{}: {} states × {runs} runs, alternating per state", journal.display(), states.len());
    println!("| codec | median bytes | max bytes | median encode + decode (µs) |");
    println!("|---|---:|---:|---:|");
    println!("| JSON (serde_json) | {jb} | {jmax} | {:.2} |", jt as f64 / 1e3);
    println!("| StateItem slice | {bb} | {bmax} | {:.2} |", bt as f64 / 1e3);
    println!("JSON / StateItem: bytes {:.2}×, time {:.2}×", jb as f64 / bb as f64, jt as f64 / bt as f64);
    Ok(())
}

/// The hierarchy core's own cost per frame (no IPC) for the frames every transport carries:
/// one grouping edit, then `n` frames without commands, then `n` that move group 1.
fn bench_core(dir: &Path, n: u64) -> Result<()> {
    let scene = scene()?;
    let dir = tempfile::tempdir_in(dir).or_else(|_| tempfile::tempdir())?;
    let mut core = HierarchyCore::new(&dir.path().join("j.mcap"), 1);
    core.start(&spec(&scene)?)?;
    let mut times = Vec::with_capacity(1 + 2 * n as usize);
    for i in 1..=1 + 2 * n {
        let m = frame_msg(i, &commands(&scene, i, n))?;
        let t = Instant::now();
        let h = core.handle(&m)?;
        times.push(t.elapsed().as_nanos() as u64);
        anyhow::ensure!(h.is_some(), "frame {i} not handled");
    }
    for (name, range) in [("no edit", 1..1 + n as usize), ("edit", 1 + n as usize..1 + 2 * n as usize)] {
        println!("{name}: per tenth of the phase, p50 / p99 / max (µs)");
        let phase = &times[range];
        for (k, part) in phase.chunks(phase.len().div_ceil(10)).enumerate() {
            let mut v = part.to_vec();
            v.sort_unstable();
            let at = |q: f64| v[((v.len() - 1) as f64 * q).round() as usize] as f64 / 1e3;
            println!("  {:>3}%: {:8.1} {:8.1} {:8.1}", (k + 1) * 10, at(0.5), at(0.99), at(1.0));
        }
    }
    Ok(())
}

fn main() -> Result<()> {
    let mut args = <Args as clap::Parser>::parse();
    if args.smoke {
        (args.frames, args.runs) = (200, 1);
    }
    let Args { frames: n, runs, journal_dir: dir, role, poll_us, core_only, state_codec, state_journal, .. } = args;
    if state_codec {
        let journal = state_journal.unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/journals/gear-train.mcap"));
        anyhow::ensure!(runs > 0, "--runs needs at least 1");
        return bench_state_codec(&journal, runs);
    }
    match role.as_deref() {
        Some("hierarchy") => return role_hierarchy(&dir, poll_us),
        Some("hull") => return role_hull(&dir),
        Some(r) => bail!("unknown role {r}"),
        None => {}
    }
    if core_only {
        anyhow::ensure!(n > 0, "--frames needs at least 1");
        return bench_core(&dir, n);
    }
    if runs == 0 || n == 0 || poll_us == 0 {
        bail!("--runs, --frames and --poll-us need at least 1 (the blocking pair runs anyway)");
    }
    let work = dir.join(format!("tandem-bench-ipc-{}", std::process::id()));
    std::fs::create_dir_all(&work)?;
    let exe = std::env::current_exe()?;
    let bin = exe.parent().context("no folder")?.to_path_buf();
    for b in ["tandem-hierarchy", "tandem-hull"] {
        if !bin.join(b).exists() {
            bail!("{b} is not next to bench-ipc: cargo build --release --bins -p tandem-hierarchy -p tandem-hull");
        }
    }
    eprintln!("bench-ipc: {runs} runs of {n} frames per measurement, journals in {}; polling pair: {poll_us} µs", work.display());
    let mut all = Vec::new();
    for r in 0..runs {
        let t = Instant::now();
        let ice_poll = bench_iceoryx2(&bin, &work, n, poll_us)?;
        let uds_poll = bench_uds(&work, n, poll_us)?;
        let ice_block = bench_iceoryx2(&bin, &work, n, 0)?;
        let uds_block = bench_uds(&work, n, 0)?;
        eprintln!("  run {}/{runs} done in {:.1} s", r + 1, t.elapsed().as_secs_f64());
        all.push(Run { ice_poll, ice_block, uds_poll, uds_block });
    }
    let _ = std::fs::remove_dir_all(&work);
    println!("| measurement ({runs} runs × {n} frames; median over runs of p50 / p99, max over runs; µs) | iceoryx2, poll {poll_us} µs | socket + JSON, poll {poll_us} µs | p99 socket / iceoryx2, polling | iceoryx2, blocking | socket + JSON, blocking | p99 socket / iceoryx2, blocking |");
    println!("|---|---|---|---|---|---|---|");
    type Pick = fn(&Samples) -> &Vec<u64>;
    let rows: [(&str, Pick); 3] = [
        ("frame → ack, no edit", |s| &s.ack_plain_ns),
        ("frame → ack, edit (fsync on tmpfs)", |s| &s.ack_edit_ns),
        ("frame → hull set received (edit)", |s| &s.hull_ns),
    ];
    for (name, pick) in rows {
        let col = |f: fn(&Run) -> &Samples| over_runs(all.iter().map(|r| pick(f(r)).clone()).collect());
        let (a50, a99, amax) = col(|r| &r.ice_poll);
        let (b50, b99, bmax) = col(|r| &r.uds_poll);
        let (c50, c99, cmax) = col(|r| &r.ice_block);
        let (d50, d99, dmax) = col(|r| &r.uds_block);
        println!(
            "| {name} | {a50:.1} / {a99:.1} / {amax:.0} | {b50:.1} / {b99:.1} / {bmax:.0} | {:.2}× | {c50:.1} / {c99:.1} / {cmax:.0} | {d50:.1} / {d99:.1} / {dmax:.0} | {:.2}× |",
            b99 / a99,
            d99 / c99
        );
    }
    if runs > 1 {
        println!();
        println!("per run, frame → ack (no edit) p99 in µs: iceoryx2 polling / socket polling / iceoryx2 blocking / socket blocking");
        for (k, r) in all.iter_mut().enumerate() {
            let p = |v: &mut Vec<u64>| pct(v).1;
            println!("  run {}: {:.1} / {:.1} / {:.1} / {:.1}", k + 1, p(&mut r.ice_poll.ack_plain_ns), p(&mut r.uds_poll.ack_plain_ns), p(&mut r.ice_block.ack_plain_ns), p(&mut r.uds_block.ack_plain_ns));
        }
    }
    Ok(())
}
