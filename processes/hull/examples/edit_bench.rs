//! Times all hulls of the gear-train scene after one edit, as `bench-hull --edit-only` does,
//! without building tandem-tools (development aid; the benchmark of record is bench-hull).
//!
//! Usage: `edit_bench [EDITS] [--dump] [--parallel]`: median, p90 and max of the update after moving gear c
//! by ±1 mm, plus the vertex count of every group hull; `--dump` also prints a digest of every
//! hull (vertices and faces, bit for bit) so that two builds can be compared.
use anyhow::{bail, Context, Result};
use std::path::Path;
use std::time::Instant;
use tandem_hull::{GroupHullInput, GroupPadding, HullCache, MemberGeometry, RigidPose};

/// The gear-train scene's groups as recorded in tests/journals/gear-train.mcap (same as
/// bench-hull's).
fn gear_train_groups() -> Result<Vec<GroupHullInput>> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/journals/gear-train.mcap");
    let journal = tandem_journal::Journal::open(&path)?;
    let state = journal.replay()?;
    let scene = &journal.scene;
    let mut inputs = Vec::new();
    for g in state.groups() {
        let mut members = Vec::new();
        for &o in &g.objects {
            let object = scene
                .objects
                .get(o as usize)
                .with_context(|| format!("no object {o}"))?;
            let mesh = object.geometry.try_tessellate()?;
            let pose = state.objects()[o as usize].pose;
            members.push(MemberGeometry {
                points_m: mesh.vertices.into(),
                pose: RigidPose {
                    rotation: pose.rotation,
                    translation_m: pose.translation,
                },
            });
        }
        inputs.push(GroupHullInput {
            group: g.id.0,
            members,
            children: g.children.iter().map(|c| c.0).collect(),
        });
    }
    if inputs.is_empty() {
        bail!("the gear-train journal has no groups");
    }
    Ok(inputs)
}

/// Digests of every group's hull vertices (bit for bit, in order) and of the whole hulls
/// (vertices and faces).
fn digest(set: &tandem_hull::HullSet) -> String {
    let mut hv = blake3::Hasher::new();
    let mut hf = blake3::Hasher::new();
    for (id, g) in &set.hulls {
        hv.update(&id.to_le_bytes());
        for v in &g.hull.vertices {
            for c in v.to_array() {
                hv.update(&c.to_bits().to_le_bytes());
            }
        }
        for f in &g.hull.faces {
            for i in f {
                hf.update(&i.to_le_bytes());
            }
        }
    }
    hf.update(hv.clone().finalize().as_bytes());
    format!(
        "vertices {} hulls {}",
        &hv.finalize().to_hex()[..16],
        &hf.finalize().to_hex()[..16]
    )
}

fn main() -> Result<()> {
    let mut edits = 200usize;
    let mut dump = false;
    let mut parallel = false;
    for a in std::env::args().skip(1) {
        if a == "--dump" {
            dump = true;
        } else if a == "--parallel" {
            parallel = true;
        } else {
            edits = a.parse().context("EDITS must be a number")?;
        }
    }
    let groups = gear_train_groups()?;
    let pad = GroupPadding {
        member_radius_m: 0.01,
        level_step_m: 0.01,
        sphere_directions: 32,
    };
    let mut cache = HullCache::new();
    cache.set_parallel(parallel);
    let t = Instant::now();
    let set = cache.try_update(&groups, &pad)?;
    let first_ms = t.elapsed().as_secs_f64() * 1e3;
    if dump {
        println!("first digest {}", digest(&set));
    }
    let leaf = groups
        .iter()
        .position(|g| g.children.is_empty() && !g.members.is_empty())
        .context("no leaf group with members")?;
    let mut edited = groups.clone();
    let mut times = Vec::with_capacity(edits);
    for k in 0..edits {
        let dx = if k % 2 == 0 { 0.001 } else { -0.001 };
        let m = edited[leaf]
            .members
            .last_mut()
            .context("leaf group has no member")?;
        m.pose.translation_m.x += dx;
        let t = Instant::now();
        let s = cache.try_update(&edited, &pad)?;
        times.push(t.elapsed().as_secs_f64() * 1e3);
        if dump && k < 2 {
            let fresh = HullCache::new().try_update(&edited, &pad)?;
            println!(
                "edit {k} digest {} fresh {} recomputed {:?}",
                digest(&s),
                digest(&fresh),
                s.recomputed
            );
        }
    }
    times.sort_by(f64::total_cmp);
    let set = cache.try_update(&edited, &pad)?;
    println!(
        "first {:.3} ms; edit median {:.3} ms, p90 {:.3} ms, max {:.3} ms over {} edits; hull vertices {}",
        first_ms,
        times[times.len() / 2],
        times[times.len() * 9 / 10],
        times[times.len() - 1],
        times.len(),
        set.hulls
            .values()
            .map(|g| g.hull.vertices.len().to_string())
            .collect::<Vec<_>>()
            .join(" / "),
    );
    Ok(())
}
