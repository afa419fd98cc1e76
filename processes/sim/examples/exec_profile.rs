//! Where the time of the gear-train plan execution goes: MuJoCo's stage timers, contacts and
//! solver iterations per step, for model settings from the environment (`TOL`, `ITER`, `DT`).
//! The plan (seed 7, targets from default settling) is cached in `/tmp/tandem-gear-plan.json`.
use std::time::Instant;

use tandem_planner::plan::{try_plan, PlanOptions};
use tandem_robot::plan::Plan;
use tandem_robot::spec::try_problem;
use tandem_robot::RobotModel;
use tandem_sim::{try_settle, try_simulate_profiled, SimOptions, SimScene};

fn env<T: std::str::FromStr>(k: &str) -> Option<T> {
    std::env::var(k).ok().and_then(|v| v.parse().ok())
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    tandem_sim::profile::install_mujoco_clock();
    let path = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests/journals/gear-train.mcap");
    let j = tandem_journal::Journal::open(&path)?;
    let state = j.replay()?;
    let mut problem = try_problem(&j.scene, &state)?;
    let robot = RobotModel::try_ur5()?;
    let scene0 = SimScene::try_from_problem_and_scene(&problem, &j.scene)?;
    let settled0 = try_settle(&scene0, &SimOptions::default())?;
    problem.try_set_settled(&settled0.settled_poses())?;
    let cache = "/tmp/tandem-gear-plan.json";
    let plan: Plan = match std::fs::read_to_string(cache) {
        Ok(s) => serde_json::from_str(&s)?,
        Err(_) => {
            let p = try_plan(
                &problem,
                &robot,
                &PlanOptions {
                    seed: 7,
                    ..PlanOptions::default()
                },
            )
            ?;
            std::fs::write(cache, serde_json::to_string(&p)?)?;
            p
        }
    };
    let mut opts = SimOptions::default();
    let m = &mut opts.driver.model;
    if let Some(v) = env("TOL") {
        m.solver_tolerance = v;
    }
    if let Some(v) = env("ITER") {
        m.solver_iterations = v;
    }
    if std::env::var("BASELINE").is_ok() {
        *m = tandem_sim::mjcf::ModelOptions::issue8_baseline();
    }
    if let Some(v) = env("MARGIN") {
        m.robot_contact_margin_m = v;
    }
    if let Some(v) = env("SLEEP") {
        m.sleep = true;
        m.sleep_tolerance = v;
    }
    if let Some(v) = env("DT") {
        m.timestep_s = v;
    }
    eprintln!("{:?}", opts.driver.model);
    let w = Instant::now();
    let s = try_settle(&scene0, &opts)?;
    eprintln!(
        "settle: rested {} after {:.3} s sim in {:.3} s wall",
        s.rested,
        s.time_s,
        w.elapsed().as_secs_f64()
    );
    let scene = SimScene::try_from_problem_and_scene(&problem, &j.scene)?;
    let w = Instant::now();
    let (r, d) = try_simulate_profiled(&scene, &robot, &plan, None, &opts, &mut |_, _| {})?;
    let wall = w.elapsed().as_secs_f64();
    let st = d.stats();
    let (worst_mm, worst_deg) = r.worst_error();
    println!(
        "success {} collisions {} worst {worst_mm:.3} mm {worst_deg:.3} deg; sim {:.2} s wall {wall:.2} s rtf {:.1}",
        r.success, r.robot_collisions, r.sim_time_s, r.real_time_factor
    );
    for e in &r.objects {
        println!(
            "  {} {:.3} mm {:.3} deg",
            e.name, e.position_error_mm, e.angle_error_deg
        );
    }
    println!(
        "steps {} contacts/step {:.1} (max {}) rows/step {:.1} iterations/step {:.2} (max {})",
        st.steps,
        st.contacts_per_step(),
        st.contacts_max,
        st.constraint_rows as f64 / st.steps as f64,
        st.solver_iterations_per_step(),
        st.solver_iterations_max
    );
    let data = d.mujoco_data();
    let model = data.model();
    let mut pairs: std::collections::BTreeMap<(String, String, i32), (usize, f64)> =
        Default::default();
    for c in data.contact() {
        let b = |g: i32| {
            let name = model
                .id_to_name(mujoco_rs::prelude::MjtObjBase::mjOBJ_GEOM, g as usize)
                .unwrap_or("?")
                .to_string();
            name.split('_').next().unwrap_or("?").to_string()
        };
        let e = pairs
            .entry((b(c.geom1), b(c.geom2), c.exclude))
            .or_default();
        e.0 += 1;
        e.1 = e.1.min(c.dist);
    }
    println!("  tree sleep policies {:?}", model.tree_sleep_policy());
    let gm = model.geom_margin();
    let gg = model.geom_gap();
    for c in data.contact().iter().filter(|c| c.exclude == 1).take(4) {
        println!("  excluded contact g{} g{} dist {:e} pos {:?} frame {:?} margins {} {} gaps {} {} includemargin {}", c.geom1, c.geom2, c.dist, c.pos, &c.frame[..3], gm[c.geom1 as usize], gm[c.geom2 as usize], gg[c.geom1 as usize], gg[c.geom2 as usize], c.includemargin);
    }
    for ((a, b, x), (n, dmin)) in &pairs {
        println!("  contacts {a} - {b} exclude {x}: {n} (min dist {dmin:.2e})");
    }
    let t = d.mujoco_timers();
    let total = t.stages.first().map_or(1.0, |s| s.1);
    for (name, secs, n) in &t.stages {
        println!(
            "  {name:20} {:8.3} s {:5.1} % ({n} calls)",
            secs,
            100.0 * secs / total
        );
    }
    Ok(())
}
