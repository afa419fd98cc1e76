//! The plan's UR5 trajectories as ROS 2 `trajectory_msgs/msg/JointTrajectory` messages, in
//! rmw_zenoh's conventions (pure; docs/ros2.md): the key expression
//! `DOMAIN/TOPIC/trajectory_msgs::msg::dds_::JointTrajectory_/RIHS01_HASH`, the payload in
//! CDR (XCDR1, little-endian, with its 4-byte encapsulation header), and the attachment
//! rmw_zenoh puts on every sample (sequence number, source timestamp, source GID, in zenoh's
//! ext serialization).

use serde_json::Value;

/// The ROS 2 type.
pub const TYPE_NAME: &str = "trajectory_msgs/msg/JointTrajectory";
/// The type as rmw_zenoh names it in key expressions (the DDS-mangled name).
pub const DDS_TYPE_NAME: &str = "trajectory_msgs::msg::dds_::JointTrajectory_";
/// The type's RIHS01 hash (REP-2011) in ROS 2 Jazzy and Kilted, as `ros2 topic info -v` shows
/// it for a Jazzy joint trajectory controller; the Python check (tests/python/ros2_trajectory.py)
/// recomputes it from the message definitions with rosbags' `hash_rihs01`.
pub const TYPE_HASH: &str = "RIHS01_179b33eba59d676f6d967ac71fe35e7ca2f64b2f3928f4a018cec115e213796e";
/// The UR5's joints as ur_robot_driver names them, in the planner's joint order.
pub const UR5_JOINTS: [&str; 6] =
    ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint", "wrist_3_joint"];
/// The topic of ur_robot_driver's (scaled) joint trajectory controller.
pub const DEFAULT_TOPIC: &str = "/scaled_joint_trajectory_controller/joint_trajectory";

/// Why a plan gives no trajectories.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum Ros2Error {
    /// The payload is not a plan.
    #[error("the plan payload: {0}")]
    Plan(String),
    /// A topic name ROS 2 would refuse.
    #[error("ROS 2 topic {0:?}: expected an absolute name like /scaled_joint_trajectory_controller/joint_trajectory")]
    Topic(String),
}

/// One joint trajectory: waypoints in radians and their times from the start in seconds.
#[derive(Clone, Debug, PartialEq)]
pub struct JointTrajectory {
    /// Joint names.
    pub joint_names: Vec<String>,
    /// Positions per point (radians).
    pub positions_rad: Vec<Vec<f64>>,
    /// Time of each point from the start (seconds).
    pub times_secs: Vec<f64>,
}

/// The key expression of `topic` in `domain`.
pub fn key_expr(domain: u32, topic: &str) -> Result<String, Ros2Error> {
    let name = topic.strip_prefix('/').filter(|n| !n.is_empty() && !n.ends_with('/') && !n.contains("//"));
    let ok = name.is_some_and(|n| n.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '/'));
    match name {
        Some(n) if ok => Ok(format!("{domain}/{n}/{DDS_TYPE_NAME}/{TYPE_HASH}")),
        _ => Err(Ros2Error::Topic(topic.to_string())),
    }
}

/// The trajectories of a planner's payload (`{"plan": {...}}`, tandem_ipc_types' PlanPayload):
/// one per segment, in plan order. A failed plan has none.
pub fn trajectories(payload: &Value) -> Result<Vec<JointTrajectory>, Ros2Error> {
    let bad = |what: &str| Ros2Error::Plan(what.to_string());
    if payload.get("failed").is_some() {
        return Ok(Vec::new());
    }
    let segments = payload.pointer("/plan/segments").and_then(Value::as_array).ok_or_else(|| bad("no plan.segments"))?;
    segments
        .iter()
        .enumerate()
        .map(|(i, s)| {
            let t = s.get("trajectory").ok_or_else(|| bad(&format!("segment {i} has no trajectory")))?;
            let numbers = |v: &Value| v.as_array().map(|a| a.iter().map(Value::as_f64).collect::<Option<Vec<f64>>>());
            let positions: Vec<Vec<f64>> = t
                .get("waypoints")
                .and_then(Value::as_array)
                .and_then(|w| w.iter().map(|p| numbers(p).flatten()).collect())
                .ok_or_else(|| bad(&format!("segment {i}: waypoints")))?;
            let times = t.get("times_secs").and_then(|v| numbers(v).flatten()).ok_or_else(|| bad(&format!("segment {i}: times_secs")))?;
            if positions.len() != times.len() || positions.iter().any(|p| p.len() != UR5_JOINTS.len()) {
                return Err(bad(&format!("segment {i}: {} waypoints of 6 joints for {} times", positions.len(), times.len())));
            }
            Ok(JointTrajectory { joint_names: UR5_JOINTS.iter().map(|s| s.to_string()).collect(), positions_rad: positions, times_secs: times })
        })
        .collect()
}

/// A CDR (XCDR1, little-endian) writer: alignment counts from the end of the encapsulation
/// header.
struct Cdr {
    out: Vec<u8>,
}

impl Cdr {
    fn new() -> Cdr {
        // encapsulation: CDR_LE, options 0
        Cdr { out: vec![0x00, 0x01, 0x00, 0x00] }
    }
    fn align(&mut self, n: usize) {
        while !(self.out.len() - 4).is_multiple_of(n) {
            self.out.push(0);
        }
    }
    fn u32(&mut self, v: u32) {
        self.align(4);
        self.out.extend_from_slice(&v.to_le_bytes());
    }
    fn i32(&mut self, v: i32) {
        self.align(4);
        self.out.extend_from_slice(&v.to_le_bytes());
    }
    fn f64(&mut self, v: f64) {
        self.align(8);
        self.out.extend_from_slice(&v.to_le_bytes());
    }
    fn string(&mut self, s: &str) {
        self.u32(s.len() as u32 + 1);
        self.out.extend_from_slice(s.as_bytes());
        self.out.push(0);
    }
    fn f64s(&mut self, v: &[f64]) {
        self.u32(v.len() as u32);
        for x in v {
            self.f64(*x);
        }
    }
    /// builtin_interfaces Time / Duration: int32 sec, uint32 nanosec.
    fn time(&mut self, secs: f64) {
        let total_ns = (secs * 1e9).round().max(0.0) as u64;
        self.i32((total_ns / 1_000_000_000).min(i32::MAX as u64) as i32);
        self.u32((total_ns % 1_000_000_000) as u32);
    }
}

/// The CDR payload of `t` (header stamp zero: "start now"; empty frame id; positions only).
pub fn to_cdr(t: &JointTrajectory) -> Vec<u8> {
    let mut c = Cdr::new();
    c.time(0.0);
    c.string("");
    c.u32(t.joint_names.len() as u32);
    for n in &t.joint_names {
        c.string(n);
    }
    c.u32(t.positions_rad.len() as u32);
    for (p, secs) in t.positions_rad.iter().zip(&t.times_secs) {
        c.f64s(p);
        c.f64s(&[]); // velocities
        c.f64s(&[]); // accelerations
        c.f64s(&[]); // effort
        c.time(*secs);
    }
    c.out
}

/// rmw_zenoh's attachment: int64 sequence number, int64 source timestamp (ns), and the 16-byte
/// source GID as a sequence (zenoh ext serialization: LEB128 length, then the bytes).
pub fn attachment(sequence_number: i64, source_timestamp_ns: i64, gid: [u8; 16]) -> Vec<u8> {
    let mut out = Vec::with_capacity(33);
    out.extend_from_slice(&sequence_number.to_le_bytes());
    out.extend_from_slice(&source_timestamp_ns.to_le_bytes());
    out.push(16);
    out.extend_from_slice(&gid);
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn keys_follow_rmw_zenoh_and_bad_topics_are_refused() {
        assert_eq!(
            key_expr(0, "/scaled_joint_trajectory_controller/joint_trajectory").as_deref(),
            Ok(format!("0/scaled_joint_trajectory_controller/joint_trajectory/{DDS_TYPE_NAME}/{TYPE_HASH}").as_str())
        );
        for bad in ["", "/", "relative/name", "/a//b", "/a/", "/a b", "/a/*"] {
            assert!(key_expr(0, bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn a_plan_gives_one_trajectory_per_segment_and_a_failure_none() {
        let plan = json!({"plan": {"segments": [
            {"trajectory": {"waypoints": [[0.0, 1.0, 2.0, 3.0, 4.0, 5.0], [0.5, 1.5, 2.5, 3.5, 4.5, 5.5]], "times_secs": [0.0, 1.25]}},
            {"trajectory": {"waypoints": [[1.0, 1.0, 1.0, 1.0, 1.0, 1.0]], "times_secs": [0.0]}}
        ]}});
        let t = trajectories(&plan).expect("trajectories");
        assert_eq!(t.len(), 2);
        assert_eq!(t[0].positions_rad[1][5], 5.5);
        assert_eq!(t[0].times_secs, vec![0.0, 1.25]);
        assert_eq!(t[1].joint_names[0], "shoulder_pan_joint");
        assert_eq!(trajectories(&json!({"failed": "no"})), Ok(vec![]));
        let short = json!({"plan": {"segments": [{"trajectory": {"waypoints": [[1.0, 2.0]], "times_secs": [0.0]}}]}});
        assert!(trajectories(&short).is_err());
    }

    #[test]
    fn cdr_aligns_doubles_to_eight_after_the_encapsulation_header() {
        let t = JointTrajectory { joint_names: vec!["j".into()], positions_rad: vec![vec![1.5]], times_secs: vec![2.5] };
        let b = to_cdr(&t);
        assert_eq!(&b[..4], &[0, 1, 0, 0]);
        // stamp (8) | frame_id "" (4 + 1, padded to 16) | names: 1 (4), "j" (4 + 2, to 26 → 28)
        // | points: 1 (4) → 32 | positions: 1 (4) → 36, aligned to 40 | 1.5 (8) → 48 | ...
        let body = &b[4..];
        assert_eq!(&body[40..48], &1.5f64.to_le_bytes());
        assert_eq!(&body[body.len() - 8..body.len() - 4], &2i32.to_le_bytes());
        assert_eq!(&body[body.len() - 4..], &500_000_000u32.to_le_bytes());
    }
}
