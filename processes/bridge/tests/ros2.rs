//! The plan's UR5 trajectories reach ROS 2 as `trajectory_msgs/msg/JointTrajectory`: the test
//! plans the gear-train journal (tandem-planner, as `tandem plan` does), publishes the plan on
//! the robot host's `planner/plan` service as tandem-planner would, and a Python peer we did
//! not write the protocol of (eclipse-zenoh, rosbags; tests/python/ros2_trajectory.py)
//! subscribes on rmw_zenoh's key, built from rosbags' RIHS01 hash, and decodes each sample with
//! rosbags' CDR deserializer: joint names, positions and times must equal the plan's.

use std::process::Command;

use tandem_ipc_types::port::json_outlet;
use tandem_ipc_types::spec::PlanPayload;
use tandem_ipc_types::{PlanHeader, Services, Topic, LAYOUT_VERSION};

mod support;
use support::{bin_dir, dev_certs, root, test_dir, Proc};

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").and_then(|l| l.local_addr()).map(|a| a.port()).expect("a free port")
}

#[test]
fn the_plans_trajectories_decode_in_ros2_as_the_plan() {
    let journal = root().join("tests/journals/gear-train.mcap");
    let problem = tandem_robot::spec::try_problem_from_journal(&journal).expect("the gear-train journal is exported");
    let robot = tandem_robot::RobotModel::try_ur5().expect("the UR5");
    let plan = tandem_planner::plan::try_plan(&problem, &robot, &tandem_planner::plan::PlanOptions::default()).expect("a plan");
    assert!(!plan.segments.is_empty());

    let dir = test_dir("bridge-ros2");
    let certs = dev_certs(&dir.path().join("certs"), &["127.0.0.1"]);
    let (ros_port, bridge_port) = (free_port(), free_port());
    let topic = "/scaled_joint_trajectory_controller/joint_trajectory";
    let mut cmd = Command::new("python3");
    cmd.arg(root().join("processes/bridge/tests/python/ros2_trajectory.py"))
        .args(["--listen", &format!("tcp/127.0.0.1:{ros_port}"), "--domain", "0", "--topic", topic])
        .args(["--count", &plan.segments.len().to_string()]);
    let ros = Proc::spawn("python ros2 peer", cmd);
    let ready = ros.wait_for("ready ");
    assert!(ready.ends_with(tandem_bridge::ros2::TYPE_HASH), "rosbags' RIHS01 hash differs from ours: {ready}");

    let prefix = format!("tandem-bridge-ros2-{}", std::process::id());
    let mut cmd = Command::new(bin_dir().join("tandem-bridge"));
    cmd.args(["--role", "robot", "--prefix", &prefix, "--listen", &format!("tls/127.0.0.1:{bridge_port}")])
        .arg("--ca")
        .arg(certs.join("ca.pem"))
        .arg("--cert")
        .arg(certs.join("robot.pem"))
        .arg("--key")
        .arg(certs.join("robot.key"))
        .args(["--ros2-connect", &format!("tcp/127.0.0.1:{ros_port}"), "--ros2-topic", topic]);
    let bridge = Proc::spawn("robot bridge", cmd);
    bridge.wait_for("bridge ready");

    // the test is the planner: the plan on planner/plan, as tandem-planner publishes it
    let services = Services::new(&prefix).expect("services");
    let node = tandem_ipc_types::node::create_node().expect("node");
    let out = json_outlet::<PlanHeader>(&node, &services, Topic::Plan).expect("plan outlet");
    let payload = PlanPayload::Plan(serde_json::to_value(&plan).expect("plan json"));
    out.refresh().expect("connect");
    out.send_bytes(PlanHeader { layout_version: LAYOUT_VERSION, spec_seq: 7, ok: 1, reserved: 0 }, &serde_json::to_vec(&payload).expect("json"))
        .expect("publish the plan");
    bridge.wait_for("plan sent to ROS 2");

    let mut last_seq = 0;
    for (i, segment) in plan.segments.iter().enumerate() {
        let line = ros.wait_for("\"joint_names\"");
        let got: serde_json::Value = serde_json::from_str(&line).unwrap_or_else(|e| panic!("{e}: {line}"));
        let names: Vec<&str> = got["joint_names"].as_array().expect("names").iter().filter_map(|v| v.as_str()).collect();
        assert_eq!(names, tandem_bridge::ros2::UR5_JOINTS, "segment {i}");
        let positions: Vec<Vec<f64>> = serde_json::from_value(got["positions"].clone()).expect("positions");
        let want: Vec<Vec<f64>> = segment.trajectory.waypoints.iter().map(|w| w.to_vec()).collect();
        assert_eq!(positions, want, "segment {i}: positions");
        let times: Vec<f64> = serde_json::from_value(got["times_sec"].clone()).expect("times");
        assert_eq!(times.len(), segment.trajectory.times_secs.len(), "segment {i}: points");
        for (t, w) in times.iter().zip(&segment.trajectory.times_secs) {
            // a Duration carries whole nanoseconds
            assert!((t - w).abs() <= 1e-9, "segment {i}: time {t} s, the plan's {w} s");
        }
        let seq = got["sequence_number"].as_i64().expect("sequence number");
        assert!(seq > last_seq, "rmw_zenoh's sequence numbers increase: {seq} after {last_seq}");
        last_seq = seq;
        assert_eq!(got["gid_len"], 16, "a 16-byte source GID");
        assert_eq!(got["stamp"], serde_json::json!([0, 0]), "header stamp zero: start at once");
    }
}
