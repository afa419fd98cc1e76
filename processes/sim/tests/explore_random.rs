#![allow(clippy::unwrap_used, clippy::expect_used)]
use tandem_planner::plan::{try_plan, PlanOptions};
use tandem_planner::synth::{random_problem, SynthOptions};
use tandem_robot::RobotModel;
use tandem_sim::{SimOptions, SimScene};

#[test]
fn random() {
    let robot = RobotModel::try_ur5().unwrap();
    let t0 = std::time::Instant::now();
    for seed in std::env::var("SEEDS").ok().map(|s| s.split(",").map(|x| x.parse().unwrap()).collect::<Vec<u64>>()).unwrap_or((0..30).collect()) {
        let p = random_problem(seed, &SynthOptions { relative_groups: 1 + (seed % 3) as usize, nested: false, absolute_groups: (seed % 2) as usize, obstacles: (seed % 2) as usize });
        let plan = match try_plan(&p, &robot, &PlanOptions::default()) { Ok(p) => p, Err(e) => { eprintln!("seed {seed}: plan failed {e}"); continue } };
        let scene = SimScene::try_from_problem(&p).unwrap();
        if std::env::var("DBG").is_ok() {
            for (i, o) in scene.objects.iter().enumerate() { eprintln!("obj{i} {} start {:.3?} final {:.3?} parts {:?}", o.name, o.start_pose.translation, plan.object_poses.iter().find(|q| q.object == o.name).map(|q| q.pose.translation), o.parts[0].shape); }
            for s in &plan.segments { eprintln!("{:?} {}", s.kind, s.object); }
        }
        match tandem_sim::try_simulate_profiled(&scene, &robot, &plan, None, &SimOptions::default(), &mut |_, _| {}) {
            Ok((r, d)) => {
                eprintln!("stats {:?}", d.stats());
                let (mm, deg) = r.worst_error();
                eprintln!("seed {seed}: n {} ok {} worst {mm:.2} mm {deg:.2} deg unintended {} coll {} {:?}", p.objects.len(), r.success, r.unintended_contacts, r.robot_collisions, r.unintended_contact_list.iter().map(|c| format!("{}-{}@{:.2} {:.2}mm", c.robot_part, c.other, c.start_s, c.max_depth_mm)).collect::<Vec<_>>());
            }
            Err(e) => eprintln!("seed {seed}: n {} ERROR {e}", p.objects.len()),
        }
    }
    eprintln!("total {:.1} s", t0.elapsed().as_secs_f64());
}
