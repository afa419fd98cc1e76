//! `tandem-sim`: settles every assembly spec (authored poses, then gravity and contact, then
//! rest, and the same from the start poses) and publishes the settled poses as the planner's
//! starts and targets; then executes the planner's plan in MuJoCo. Publishes the simulation
//! state (joint states and every object's pose) at the driver's state rate (60 Hz of simulated
//! time) while it runs, then the report (with the settling displacements, or the reason the plan could not be executed); the latest of each
//! is kept for late joiners. Blocks on a wait set; stops cleanly on SIGINT or SIGTERM (a run
//! under way is finished first).

use std::time::Duration;

use anyhow::Context;
use clap::Parser;
use tandem_ipc_types::convert::pose_to_wire;
use tandem_ipc_types::shell::{Shell, Wake};
use tandem_ipc_types::spec::{decode_spec, PlanPayload, TargetsPayload};
use tandem_ipc_types::{
    AssemblySpecHeader, ObjectPoseWire, PlanHeader, SimReportHeader, SimStateHeader, TargetsHeader, Topic,
    LAYOUT_VERSION,
};
use tandem_robot::plan::Plan;
use tandem_sim::export::ExecutionClock;
use tandem_sim::{try_execute_export, try_settle_export, SettleResult, SimOptions, SimReport};

/// Command-line arguments.
#[derive(Debug, Parser)]
#[command(name = "tandem-sim", version, about)]
struct Args {
    /// Service prefix of the session.
    #[arg(long, default_value = "tandem")]
    prefix: String,
    /// Simulation states published per simulated second.
    #[arg(long, default_value_t = 60.0)]
    state_rate_hz: f64,
    /// How often late joiners are connected, in milliseconds.
    #[arg(long, default_value_t = 100)]
    connect_interval_ms: u64,
}

type StateOut = tandem_ipc_types::port::SliceOutlet<ObjectPoseWire, SimStateHeader>;

/// Settles the spec's authored poses (the planner's targets).
fn settle(spec: &[u8]) -> Result<SettleResult, String> {
    let (scene, state) = decode_spec(spec).map_err(|e| e.to_string())?;
    try_settle_export(&scene, &state, &SimOptions::default()).map_err(|e| e.to_string())
}

fn run(spec: &[u8], settled: &SettleResult, plan: &Plan, spec_seq: u64, rate_hz: f64, out: &StateOut) -> Result<SimReport, String> {
    let (scene, state) = decode_spec(spec).map_err(|e| e.to_string())?;
    let mut opts = SimOptions::default();
    opts.driver.state_rate_hz = rate_hz;
    let mut clock = ExecutionClock::new(plan, &opts);
    let mut items: Vec<ObjectPoseWire> = Vec::new();
    let mut send_error: Option<String> = None;
    let mut last: Option<SimStateHeader> = None;
    let report = try_execute_export(&scene, &state, Some(settled), plan, &opts, &mut |j, poses| {
        let stamp = clock.stamp(j.time_s);
        items.clear();
        items.extend(poses.iter().enumerate().map(|(i, p)| ObjectPoseWire { object: i as u32, reserved: 0, pose: pose_to_wire(p) }));
        let header = SimStateHeader {
            layout_version: LAYOUT_VERSION,
            spec_seq,
            sim_time_ns: (stamp.since_s * 1e9).round() as u64,
            joint_positions_rad: j.positions_rad,
            joint_velocities_rad_per_s: j.velocities_rad_per_s,
            segment: stamp.segment as u32,
            done: 0,
            state_index: stamp.index,
        };
        if let Err(e) = out.send_slice(header, &items) {
            send_error.get_or_insert(e.to_string());
        }
        last = Some(header);
    })
    .map_err(|e| e.to_string())?;
    if let Some(h) = last {
        // the last state again, marked as the end of the run
        if let Err(e) = out.send_slice(SimStateHeader { done: 1, ..h }, &items) {
            send_error.get_or_insert(e.to_string());
        }
    }
    if let Some(e) = send_error {
        tracing::warn!("some simulation states were not published: {e}");
    }
    Ok(report)
}

fn main() -> anyhow::Result<()> {
    tandem_ipc_types::runtime::init_tracing();
    let args = Args::parse();
    if !(args.state_rate_hz.is_finite() && args.state_rate_hz > 0.0) {
        anyhow::bail!("--state-rate-hz must be positive, got {}", args.state_rate_hz);
    }
    let shell = Shell::open(&args.prefix)?;
    let spec_in = shell.json_inlet::<AssemblySpecHeader>(Topic::Spec)?;
    let plan_in = shell.json_inlet::<PlanHeader>(Topic::Plan)?;
    let states = shell.slice_outlet::<ObjectPoseWire, SimStateHeader>(Topic::Sim)?;
    let reports = shell.json_outlet::<SimReportHeader>(Topic::SimReport)?;
    let targets = shell.json_outlet::<TargetsHeader>(Topic::Targets)?;
    tracing::info!("waiting for a plan on {}", shell.services().text(Topic::Plan));
    let mut spec: Option<(AssemblySpecHeader, Vec<u8>)> = None;
    let mut plan: Option<(PlanHeader, Vec<u8>)> = None;
    let mut done: Option<(u64, Vec<u8>)> = None;
    let mut settled: Option<(u64, Result<SettleResult, String>)> = None;
    let step = |wake: Wake| -> anyhow::Result<()> {
        if wake.tick {
            states.refresh()?;
            reports.refresh()?;
            targets.refresh()?;
        }
        while let Some(s) = spec_in.subscriber.receive().context("receiving the assembly spec")? {
            spec = Some((*s.user_header(), s.payload().to_vec()));
        }
        while let Some(s) = plan_in.subscriber.receive().context("receiving the plan")? {
            plan = Some((*s.user_header(), s.payload().to_vec()));
        }
        let Some((sh, sbytes)) = &spec else { return Ok(()) };
        tandem_ipc_types::runtime::check_layout("hierarchy", sh.layout_version)?;
        if settled.as_ref().map(|(seq, _)| *seq) != Some(sh.seq) {
            tracing::info!(seq = sh.seq, "assembly spec received: settling");
            let result = settle(sbytes);
            let (ok, payload) = match &result {
                Ok(r) => {
                    let max_mm = r.entries.iter().map(|e| e.displacement_mm).fold(0.0, f64::max);
                    tracing::info!(seq = sh.seq, rested = r.rested, sim_time_s = r.time_s, max_displacement_mm = max_mm, "settled targets published");
                    (1, TargetsPayload::Settled {
                        poses: r.poses.clone(),
                        start_poses: r.start_poses.clone(),
                        displacement_mm: r.entries.iter().map(|e| e.displacement_mm).collect(),
                        rested: r.rested,
                    })
                }
                Err(reason) => {
                    tracing::warn!(seq = sh.seq, "no settled targets: {reason}");
                    (0, TargetsPayload::Failed(reason.clone()))
                }
            };
            let header = TargetsHeader { layout_version: LAYOUT_VERSION, spec_seq: sh.seq, ok, reserved: 0 };
            targets.send_bytes(header, &serde_json::to_vec(&payload)?)?;
            settled = Some((sh.seq, result));
        }
        let Some((ph, pbytes)) = &plan else { return Ok(()) };
        tandem_ipc_types::runtime::check_layout("planner", ph.layout_version)?;
        if sh.seq != ph.spec_seq || done.as_ref().is_some_and(|(s, b)| *s == ph.spec_seq && b == pbytes) {
            return Ok(());
        }
        let payload: PlanPayload = serde_json::from_slice(pbytes).context("decoding the plan")?;
        let result = match payload {
            PlanPayload::Failed(reason) => Err(format!("nothing to execute: the planner found no plan ({reason})")),
            PlanPayload::Plan(v) => match serde_json::from_value::<Plan>(v) {
                Err(e) => Err(format!("the plan does not decode: {e}")),
                Ok(p) => match &settled {
                    Some((seq, Ok(settle))) if *seq == ph.spec_seq => {
                        tracing::info!(seq = ph.spec_seq, segments = p.segments.len(), "plan received: executing");
                        run(sbytes, settle, &p, ph.spec_seq, args.state_rate_hz, &states)
                    }
                    Some((_, Err(reason))) => Err(format!("nothing to execute: {reason}")),
                    _ => Err("the plan is for another assembly spec than the settled one".to_string()),
                },
            },
        };
        let (header, body) = match &result {
            Ok(r) => {
                tracing::info!(success = r.success, sim_time_s = r.sim_time_s, collisions = r.robot_collisions, "simulation report published");
                (SimReportHeader { layout_version: LAYOUT_VERSION, spec_seq: ph.spec_seq, ok: 1, success: u32::from(r.success) }, serde_json::to_vec(r)?)
            }
            Err(reason) => {
                tracing::warn!(seq = ph.spec_seq, "no simulation: {reason}");
                (SimReportHeader { layout_version: LAYOUT_VERSION, spec_seq: ph.spec_seq, ok: 0, success: 0 }, serde_json::to_vec(&serde_json::json!({ "error": reason }))?)
            }
        };
        reports.send_bytes(header, &body)?;
        done = Some((ph.spec_seq, pbytes.clone()));
        Ok(())
    };
    shell.run(&[&spec_in, &plan_in], Duration::from_millis(args.connect_interval_ms), step)?;
    Ok(())
}
