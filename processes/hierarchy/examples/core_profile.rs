//! `cargo run --release -p tandem-hierarchy --example core_profile [-- FRAMES]`: the hierarchy
//! core's own cost per frame (no IPC), the same frames bench-ipc sends: one grouping edit, then
//! FRAMES frames without commands, then FRAMES frames that move group 1 by a millimetre. Prints
//! p50 / p99 / max per tenth of each phase, so a cost that grows with the journal shows.

use std::time::Instant;

use glam::DVec3;
use tandem_hierarchy::HierarchyCore;
use tandem_ipc_types::{command_to_wire, frame_kind, FrameMsg, SessionSpec, LAYOUT_VERSION};
use tandem_journal::{Command, GroupId, Pose};

fn main() -> anyhow::Result<()> {
    let n: u64 = std::env::args().nth(1).map(|s| s.parse()).transpose()?.unwrap_or(100_000);
    let scene = tandem_journal::scene::load_bundled_scene("fixture")?;
    let dir = tempfile::tempdir_in("/dev/shm").or_else(|_| tempfile::tempdir())?;
    let mut core = HierarchyCore::new(&dir.path().join("j.mcap"), 1);
    core.start(&SessionSpec { scene_json: scene.to_canonical_json()?, frame_schema: None, extra_metadata: Default::default() })?;
    let mut times = Vec::new();
    for i in 1..=1 + 2 * n {
        let cmds = if i == 1 {
            vec![Command::CreateGroup { objects: vec![scene.objects[0].name.clone()] }]
        } else if i <= 1 + n {
            vec![]
        } else {
            let x = if i.is_multiple_of(2) { 0.001 } else { 0.0 };
            vec![Command::SetGroupPose { group: GroupId(1), pose: Pose::from_translation(DVec3::new(x, 0.0, 0.0)) }]
        };
        let mut m = FrameMsg { layout_version: LAYOUT_VERSION, kind: frame_kind::FRAME, frame_index: i, command_count: cmds.len() as u32, ..FrameMsg::default() };
        m.frame.time_ns = i * 11_111_111;
        for (k, c) in cmds.iter().enumerate() {
            m.commands[k] = command_to_wire(c)?;
        }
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
