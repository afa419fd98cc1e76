//! `tandem-planner`: on export, builds the planning problem from the assembly spec (the scene
//! and the exported hierarchy) with the starts and targets the simulator settled for it (tandem-sim
//! publishes them), plans it for the UR5 and publishes the plan, or the reason planning failed
//! in plain words (kept for late joiners). Blocks on a wait set; stops
//! cleanly on SIGINT or SIGTERM (a plan under way is finished first).

use std::time::{Duration, Instant};

use anyhow::Context;
use clap::Parser;
use tandem_ipc_types::shell::{Shell, Wake};
use tandem_ipc_types::spec::{decode_spec, PlanPayload, TargetsPayload};
use tandem_ipc_types::{
    AssemblySpecHeader, PlanHeader, TargetsHeader, Topic, LAYOUT_VERSION,
};
use tandem_planner::plan::try_plan_ur5;
use tandem_robot::problem::SettledPoses;
use tandem_robot::spec::try_problem;

/// Command-line arguments.
#[derive(Debug, Parser)]
#[command(name = "tandem-planner", version, about)]
struct Args {
    /// Service prefix of the session.
    #[arg(long, default_value = "tandem")]
    prefix: String,
    /// Seed of the planner's random choices.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// How often late joiners are connected, in milliseconds.
    #[arg(long, default_value_t = 100)]
    connect_interval_ms: u64,
}

fn plan(bytes: &[u8], targets: &[u8], seed: u64) -> Result<serde_json::Value, String> {
    let (scene, state) = decode_spec(bytes).map_err(|e| e.to_string())?;
    let mut problem = try_problem(&scene, &state)
        .map_err(|e| format!("the assembly spec is not a planning problem: {e}"))?;
    match serde_json::from_slice::<TargetsPayload>(targets)
        .map_err(|e| format!("the settled targets do not decode: {e}"))?
    {
        TargetsPayload::Failed(reason) => return Err(format!("no settled targets: {reason}")),
        TargetsPayload::Settled { poses, start_poses, .. } => {
            let settled = SettledPoses { starts: start_poses, targets: poses };
            problem.try_set_settled(&settled).map_err(|e| format!("the settled poses: {e}"))?;
        }
    }
    let plan = try_plan_ur5(&problem, seed).map_err(|e| format!("planning failed: {e}"))?;
    serde_json::to_value(&plan).map_err(|e| e.to_string())
}

fn main() -> anyhow::Result<()> {
    tandem_ipc_types::runtime::init_tracing();
    let args = Args::parse();
    let shell = Shell::open(&args.prefix)?;
    let spec_in = shell.json_inlet::<AssemblySpecHeader>(Topic::Spec)?;
    let targets_in = shell.json_inlet::<TargetsHeader>(Topic::Targets)?;
    let out = shell.json_outlet::<PlanHeader>(Topic::Plan)?;
    tracing::info!(
        "waiting for an export on {} and its settled targets on {}",
        shell.services().text(Topic::Spec),
        shell.services().text(Topic::Targets)
    );
    let mut last: Option<(u64, String)> = None;
    let mut spec: Option<(AssemblySpecHeader, Vec<u8>)> = None;
    let mut targets: Option<(TargetsHeader, Vec<u8>)> = None;
    let step = |wake: Wake| -> anyhow::Result<()> {
        if wake.tick {
            out.refresh()?;
        }
        while let Some(sample) = spec_in
            .subscriber
            .receive()
            .context("receiving the assembly spec")?
        {
            spec = Some((*sample.user_header(), sample.payload().to_vec()));
        }
        while let Some(sample) = targets_in
            .subscriber
            .receive()
            .context("receiving the settled targets")?
        {
            targets = Some((*sample.user_header(), sample.payload().to_vec()));
        }
        let (Some((h, bytes)), Some((th, tbytes))) = (&spec, &targets) else {
            return Ok(());
        };
        tandem_ipc_types::runtime::check_layout("hierarchy", h.layout_version)?;
        tandem_ipc_types::runtime::check_layout("sim", th.layout_version)?;
        if th.spec_seq != h.seq {
            // the simulator has not settled this spec yet
            return Ok(());
        }
        let key = (h.seq, h.state_hash.as_str().unwrap_or_default().to_string());
        if last.as_ref() == Some(&key) {
            return Ok(());
        }
        tracing::info!(
            seq = h.seq,
            "assembly spec and settled targets received: planning"
        );
        let start = Instant::now();
        let (ok, payload) = match plan(bytes, tbytes, args.seed) {
            Ok(p) => (1, PlanPayload::Plan(p)),
            Err(reason) => (0, PlanPayload::Failed(reason)),
        };
        match &payload {
            PlanPayload::Plan(_) => tracing::info!(
                seq = h.seq,
                secs = start.elapsed().as_secs_f64(),
                "plan published"
            ),
            PlanPayload::Failed(r) => tracing::warn!(seq = h.seq, "no plan: {r}"),
        }
        let header = PlanHeader {
            layout_version: LAYOUT_VERSION,
            spec_seq: h.seq,
            ok,
            reserved: 0,
        };
        out.send_bytes(header, &serde_json::to_vec(&payload)?)?;
        last = Some(key);
        Ok(())
    };
    shell.run(&[&spec_in, &targets_in], Duration::from_millis(args.connect_interval_ms), step)?;
    Ok(())
}
