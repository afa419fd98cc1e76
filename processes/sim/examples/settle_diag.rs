//! Settling diagnostics on a journal's scene: per object, the largest speed in each 0.5 s of
//! simulated time, and the contact count (`settle_diag JOURNAL [multiccd]`).
#![allow(clippy::unwrap_used)]
use mujoco_rs::prelude::*;
use tandem_robot::spec::try_problem;
use tandem_sim::mjcf::{try_to_mjcf, InitialPoses, ModelOptions};
use tandem_sim::SimScene;

fn main() {
    let path = std::env::args().nth(1).unwrap();
    let j = tandem_journal::Journal::open(std::path::Path::new(&path)).unwrap();
    let state = j.replay().unwrap();
    let p = try_problem(&j.scene, &state).unwrap();
    let scene = SimScene::try_from_problem_and_scene(&p, &j.scene).unwrap();
    let mut xml = try_to_mjcf(
        &scene,
        None,
        InitialPoses::Authored,
        &ModelOptions::default(),
    )
    .unwrap();
    if let Some(extra) = std::env::args().nth(2) {
        xml = xml.replace(
            "gravity=\"0 0 -9.81\"/>",
            &format!("gravity=\"0 0 -9.81\">{extra}</option>"),
        );
    }
    if let Some(b) = std::env::args().nth(3) {
        xml = xml.replace("noslip_iterations=\"0\"", &b);
    }
    if let Ok(ts) = std::env::var("TIMESTEP") {
        xml = xml.replace("timestep=\"0.002\"", &format!("timestep=\"{ts}\""));
    }
    if let Ok(c) = std::env::var("CONDIM") {
        xml = xml.replace("condim=\"4\"", &format!("condim=\"{c}\""));
    }
    if std::env::var("TABLE_PLANE").is_ok() {
        let t = &scene.table;
        let line = xml
            .lines()
            .find(|l| l.contains("name=\"table\""))
            .unwrap()
            .to_string();
        let plane = format!(
            r#"    <geom name="table" type="plane" pos="{} {} 0" size="{} {} 0.01" friction="{} 0.005 0.0001"/>"#,
            t.center_m.x, t.center_m.y, t.half_extents_m.x, t.half_extents_m.y, t.friction
        );
        xml = xml.replace(&line, &plane);
    }
    eprintln!(
        "{}",
        xml.lines().find(|l| l.contains("<option")).unwrap_or("")
    );
    let model = MjModel::from_xml_string(&xml).unwrap();
    let mut data = MjData::new(&model);
    data.forward();
    let nobj = scene.objects.len();
    for w in 0..10 {
        let mut vmax = vec![0.0f64; nobj];
        let mut ncon = 0;
        let mut lin = vec![0.0f64; nobj];
        let steps = (0.5
            / std::env::var("TIMESTEP")
                .ok()
                .and_then(|t| t.parse::<f64>().ok())
                .unwrap_or(0.002))
        .round() as usize;
        for _ in 0..steps {
            data.step();
            let qv = data.qvel();
            for i in 0..nobj {
                for k in 0..6 {
                    vmax[i] = vmax[i].max(qv[6 * i + k].abs());
                }
                {
                    let r =
                        tandem_sim::rest_speed(scene.objects[i].symmetry, &qv[6 * i..6 * i + 6]);
                    lin[i] = lin[i].max(r);
                }
            }
            ncon = ncon.max(data.contact().len());
        }
        let z: Vec<String> = (0..nobj)
            .map(|i| format!("{:.4}", data.qpos()[7 * i + 2]))
            .collect();
        println!(
            "  lin {:?}",
            lin.iter().map(|v| format!("{v:.1e}")).collect::<Vec<_>>()
        );
        println!(
            "t {:.1}: vmax {} ncon {ncon} z {:?}",
            (w + 1) as f64 * 0.5,
            vmax.iter()
                .map(|v| format!("{v:.1e}"))
                .collect::<Vec<_>>()
                .join(" "),
            z
        );
    }
    for o in &scene.objects {
        println!("{} {:?}", o.name, o.parts.len());
    }
}
