//! Placement at full fidelity (issue 21): real footprints where circles cannot fit, and
//! reachability in the loop.
#![allow(clippy::unwrap_used)]

mod common;

use glam::{DQuat, DVec2, DVec3};
use tandem_journal::{Geometry, Pose};
use tandem_planner::placement::{try_place, Fingers, Footprints, PlacementOptions};
use tandem_planner::plan::{try_plan, PlanOptions};
use tandem_robot::problem::{GroupInput, GroupMode, ObjectInput, PlanningProblem, Table};
use tandem_robot::shape::{parts_of_geometry, PartsFor, Shape, ShapePart};
use tandem_robot::RobotModel;

fn object(name: &str, parts: Vec<ShapePart>, start: Pose, authored: Pose) -> ObjectInput {
    ObjectInput { name: name.into(), parts, start_pose: start, authored_pose: authored, grasp: None }
}

fn root_group(id: &str, mode: GroupMode, objects: &[&str]) -> GroupInput {
    GroupInput {
        id: id.into(),
        mode,
        parent: None,
        objects: objects.iter().map(|o| o.to_string()).collect(),
        children: vec![],
    }
}

/// Three 25 × 8 × 1 cm plates and five spur gears (module 2 mm, 16 teeth, 1 cm wide) on a
/// 45 × 35 cm table centred 0.45 m in front of the robot base; each object its own relative
/// group, authored far off the table, waiting in a row beside the table (y < −0.2 m).
fn plates_and_gears() -> PlanningProblem {
    let plate = vec![ShapePart::at_origin(Shape::Box { half_extents_m: DVec3::new(0.125, 0.04, 0.005) })];
    let gear = parts_of_geometry(
        &Geometry::SpurGear {
            module_m: 0.002,
            teeth: 16,
            face_width_m: 0.01,
            bore_radius_m: 0.004,
            pressure_angle_deg: 20.0,
        },
        PartsFor::Planning,
    )
    .unwrap();
    let mut objects = Vec::new();
    let mut groups = Vec::new();
    for k in 0..3 {
        let name = format!("plate{k}");
        let start = Pose::from_xyz_yaw(DVec3::new(0.25 + 0.27 * k as f64, -0.30, 0.005), 0.0);
        let authored = Pose::from_xyz_yaw(DVec3::new(3.0, 3.0 + 0.1 * k as f64, 0.005), 0.0);
        objects.push(object(&name, plate.clone(), start, authored));
        groups.push(root_group(&format!("P{k}"), GroupMode::Relative, &[&name]));
    }
    for k in 0..5 {
        let name = format!("gear{k}");
        let start = Pose::from_xyz_yaw(DVec3::new(0.25 + 0.1 * k as f64, -0.40, 0.005), 0.0);
        let authored = Pose::from_xyz_yaw(DVec3::new(4.0 + 0.1 * k as f64, 3.0, 0.005), 0.0);
        objects.push(object(&name, gear.clone(), start, authored));
        groups.push(root_group(&format!("G{k}"), GroupMode::Relative, &[&name]));
    }
    PlanningProblem {
        objects,
        groups,
        table: Table { center_m: DVec2::new(0.45, 0.0), half_extents_m: DVec2::new(0.225, 0.175), thickness_m: 0.05 },
        obstacles: vec![],
        robot_base: Pose::IDENTITY,
    }
}

#[test]
fn plates_and_gears_fit_by_their_outlines_where_circles_do_not() {
    let p = plates_and_gears();
    let robot = RobotModel::try_ur5().unwrap();
    let circles = PlacementOptions { footprints: Footprints::Circles, ..PlacementOptions::default() };
    let err = try_place(&p, &circles).expect_err("the circle model cannot fit three plates");
    eprintln!("circle model: {err}");
    let opts = PlacementOptions { fingers: Fingers::of_robot(&robot, 0.01), ..PlacementOptions::default() };
    let placed = try_place(&p, &opts).unwrap();
    let fin = &placed.object_poses;
    // Checked here with parry3d's distance between the parts' convex hulls and their corners
    // against the table, not with the placement's own constraint values.
    let n = p.objects.len();
    let mut closest = f64::INFINITY;
    for a in 0..n {
        for b in a + 1..n {
            let d = common::hull_distance_m(&p.objects[a].parts, &fin[a], &p.objects[b].parts, &fin[b]);
            assert!(
                d >= opts.part_gap_m - 1e-3,
                "{} and {} are {:.2} mm apart",
                p.objects[a].name,
                p.objects[b].name,
                d * 1e3
            );
            closest = closest.min(d);
        }
        let lo = p.table.center_m - p.table.half_extents_m;
        let hi = p.table.center_m + p.table.half_extents_m;
        for q in common::hull_points(&p.objects[a].parts, &fin[a], DVec3::ZERO) {
            let q = q.as_dvec3();
            assert!(
                q.x >= lo.x - 1e-3 && q.x <= hi.x + 1e-3 && q.y >= lo.y - 1e-3 && q.y <= hi.y + 1e-3,
                "{} leaves the table at {q:?}",
                p.objects[a].name
            );
            assert!(q.truncate().length() >= opts.base_keepout_m - 1e-3, "{} in the base keep-out", p.objects[a].name);
        }
        // Upright and on the table top.
        let up = fin[a].rotation * DVec3::Z;
        assert!(up.z > 1.0 - 1e-9, "{} tilted", p.objects[a].name);
        assert!((fin[a].translation.z - 0.005).abs() < 1e-6, "{} not on the table", p.objects[a].name);
    }
    eprintln!("placed in {} iterations, objective {:.4} m², closest pair {:.1} mm", placed.iterations, placed.objective, closest * 1e3);
    let _ = DQuat::IDENTITY;
}

/// A 4 × 4 × 4 cm box in its own relative group, waiting at (0.2, −0.8) m on a stand beside
/// a table that spans x from `table_x` to 1.4 m and y ±0.6 m. The placement is allowed 1.3 m
/// of reach (a longer arm's setting), so it first puts the box at the table's corner nearest
/// its start, ~1.17 m from the base axis, beyond what the UR5 reaches even with a tilted grasp
/// (about 1.06 m at table height, measured with this planner).
fn box_beside_a_far_table(table_x: f64) -> PlanningProblem {
    let parts = vec![ShapePart::at_origin(Shape::Box { half_extents_m: DVec3::splat(0.02) })];
    let start = Pose::from_xyz_yaw(DVec3::new(0.2, -0.8, 0.02), 0.0);
    let authored = Pose::from_xyz_yaw(DVec3::new(3.0, 3.0, 0.02), 0.0);
    PlanningProblem {
        objects: vec![object("box", parts, start, authored)],
        groups: vec![root_group("B", GroupMode::Relative, &["box"])],
        table: Table {
            center_m: DVec2::new((table_x + 1.4) / 2.0, 0.0),
            half_extents_m: DVec2::new((1.4 - table_x) / 2.0, 0.6),
            thickness_m: 0.05,
        },
        obstacles: vec![],
        robot_base: Pose::IDENTITY,
    }
}

fn wide_reach() -> PlanOptions {
    let mut opts = PlanOptions::default();
    opts.placement.reach_max_m = 1.3;
    opts
}

#[test]
fn an_object_placed_out_of_reach_is_placed_again_nearer_and_plans() {
    let robot = RobotModel::try_ur5().unwrap();
    let opts = wide_reach();
    let p = box_beside_a_far_table(1.0);
    let plan = try_plan(&p, &robot, &opts).unwrap_or_else(|e| panic!("{e}"));
    eprintln!("cuts: {:#?}", plan.reachability_cuts);
    assert!(!plan.reachability_cuts.is_empty(), "the first placement was reachable: the spec tests nothing");
    assert!(plan.reachability_cuts.iter().all(|c| c.contains("\"box\"")));
    let first = try_place(&p, &PlacementOptions { fingers: Fingers::of_robot(&robot, 0.01), ..opts.placement.clone() }).unwrap();
    let far = first.object_poses[0].translation.truncate().length();
    let near = plan.object_poses[0].pose.translation.truncate().length();
    eprintln!("first placement {far:.3} m from the base axis, the one that plans {near:.3} m");
    assert!(near < far - 0.02, "placed again at {near:.3} m, first at {far:.3} m");
    common::check_plan(&p, &plan, &robot, &opts);
}

#[test]
fn an_object_that_cannot_be_reached_anywhere_on_the_table_is_named() {
    let robot = RobotModel::try_ur5().unwrap();
    let p = box_beside_a_far_table(1.1);
    let err = try_plan(&p, &robot, &wide_reach()).expect_err("out of reach everywhere");
    let msg = err.to_string();
    eprintln!("{msg}");
    assert!(msg.contains("\"box\""), "{msg}");
    assert!(msg.contains("reachability cuts"), "{msg}");
}
