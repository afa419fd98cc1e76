//! `tandem-hull`: subscribes to the hierarchy's scene and state, and publishes the group hulls
//! of every new state as a hull set (incremental: only changed groups are recomputed; the
//! latest set is kept for late joiners). Blocks on a wait set; stops cleanly on SIGINT or
//! SIGTERM.

use std::time::Duration;

use anyhow::Context;
use clap::Parser;
use tandem_hull::process::StateHulls;
use tandem_hull::{scene_padding, PaddingOverrides};
use tandem_ipc_types::shell::{Shell, Wake};
use tandem_ipc_types::statewire::try_decode_published;
use tandem_ipc_types::{HullItem, HullSetHeader, SceneHeader, StateHeader, StateItem, Topic};
use tandem_journal::Scene;

/// Command-line arguments.
#[derive(Debug, Parser)]
#[command(name = "tandem-hull", version, about)]
struct Args {
    /// Service prefix of the session.
    #[arg(long, default_value = "tandem")]
    prefix: String,
    /// Padding radius around member geometry, in metres (default: the scene's `hull_padding_m`).
    #[arg(long)]
    member_radius_m: Option<f64>,
    /// Extra padding per nesting level, in metres (default: the scene's `hull_padding_m`).
    #[arg(long)]
    level_step_m: Option<f64>,
    /// How often late joiners are connected, in milliseconds.
    #[arg(long, default_value_t = 100)]
    connect_interval_ms: u64,
    /// Threads for the group hulls an edit recomputes: 1, or 2 (a parent and its child are
    /// computed side by side; used only where the machine has two or more CPUs).
    #[arg(long, default_value_t = 2, value_parser = clap::value_parser!(u8).range(1..=2))]
    threads: u8,
}

fn main() -> anyhow::Result<()> {
    tandem_ipc_types::runtime::init_tracing();
    let args = Args::parse();
    let overrides = PaddingOverrides { member_radius_m: args.member_radius_m, level_step_m: args.level_step_m };
    let shell = Shell::open(&args.prefix)?;
    let scene_in = shell.json_inlet::<SceneHeader>(Topic::Scene)?;
    let state_in = shell.slice_inlet::<StateItem, StateHeader>(Topic::State)?;
    let out = shell.slice_outlet::<HullItem, HullSetHeader>(Topic::Hulls)?;
    tracing::info!("waiting for the scene and state on {}", shell.services().text(Topic::State));
    let mut hulls: Option<(String, Scene, StateHulls)> = None;
    let mut pending: Option<(StateHeader, Vec<StateItem>)> = None;
    let mut last_hash = String::new();
    let step = |wake: Wake| -> anyhow::Result<()> {
        if wake.tick {
            out.refresh()?;
        }
        while let Some(sample) = scene_in.subscriber.receive().context("receiving the scene")? {
            tandem_ipc_types::runtime::check_layout("hierarchy", sample.user_header().layout_version)?;
            let json = std::str::from_utf8(sample.payload()).context("the scene is not UTF-8")?;
            if hulls.as_ref().is_some_and(|(j, _, _)| j == json) {
                continue;
            }
            let scene = Scene::try_from_json(json).context("decoding the scene")?;
            let padding = scene_padding(&scene, &overrides);
            tracing::info!(
                scene = %scene.name,
                objects = scene.objects.len(),
                member_radius_m = padding.member_radius_m,
                level_step_m = padding.level_step_m,
                "scene received"
            );
            let mut state_hulls = StateHulls::try_new(&scene, padding)?;
            state_hulls.set_parallel(args.threads > 1);
            hulls = Some((json.to_string(), scene, state_hulls));
            last_hash.clear();
        }
        while let Some(sample) = state_in.subscriber.receive().context("receiving the state")? {
            let h = *sample.user_header();
            tandem_ipc_types::runtime::check_layout("hierarchy", h.layout_version)?;
            pending = Some((h, sample.payload().to_vec()));
        }
        let Some((_, scene, core)) = hulls.as_mut() else { return Ok(()) };
        if let Some((h, items)) = pending.take() {
            let hash = h.state_hash.as_str().unwrap_or_default().to_string();
            if hash == last_hash {
                return Ok(());
            }
            let state = match try_decode_published(scene, &h, &items) {
                Ok(state) => state,
                Err(e) => {
                    tracing::error!(seq = h.seq, "no hull set for this state: {e}");
                    return Ok(());
                }
            };
            match core.try_update(&state) {
                Ok(set) => {
                    out.send_slice(set.header, &set.items)?;
                    tracing::debug!(seq = h.seq, groups = set.header.group_count, recomputed = set.header.recomputed_count, "hull set published");
                    last_hash = hash;
                }
                Err(e) => tracing::error!(seq = h.seq, "no hull set for this state: {e}"),
            }
        }
        Ok(())
    };
    shell.run(&[&scene_in, &state_in], Duration::from_millis(args.connect_interval_ms), step)?;
    Ok(())
}
