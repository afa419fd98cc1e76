//! Grasps: the default top grasp of a part and the candidates across it.

use glam::DVec3;
use tandem_journal::Pose;
use tandem_robot::shape::{finger_reach_m, ShapePart};
use tandem_robot::RobotModel;

use crate::footprint::{footprint, local_aabb};

/// How far below the top of its bounding box the default grasp closes on a part (metres), at
/// most; a thinner part is grasped at half its height (see [`default_grasp`]).
pub const DEFAULT_GRASP_DEPTH_M: f64 = 0.01;

/// The default grasp: TCP above the object's origin, `min(DEFAULT_GRASP_DEPTH_M, height / 2)`
/// below the top of its bounding box, tool z pointing down (world −z when the object is
/// upright), in the object frame. Half the height keeps the fingertips of a thin plate above
/// the surface it rests on.
pub fn default_grasp(parts: &[ShapePart]) -> Pose {
    let f = footprint(parts, &Pose::IDENTITY);
    let depth = DEFAULT_GRASP_DEPTH_M.min(((f.z_max_m - f.z_min_m) / 2.0).max(0.0));
    // Point the tool z along −z of the object: rotate π about the object's x axis.
    Pose::new(
        DVec3::new(f.center_m.x, f.center_m.y, f.z_max_m - depth),
        glam::DQuat::from_rotation_x(std::f64::consts::PI),
    )
}

/// Approach angles of [`grasp_candidates`] in the plane across the fingers (radians from the
/// object's axis, in steps of 45°).
const GRASP_APPROACH_STEPS: usize = 8;

/// The grasps tried when none of the four default ones (see [`default_grasp`]) works at both
/// the start and the final pose, in the object frame: a part lying on its side at its start
/// but upright at its target (a shaft, a screw) is picked across its body and turned over in the
/// hand. The fingers close along one of the object's box axes (either way round, 6 choices);
/// the tool approaches in the plane across them at every 45° (8), so besides top and side
/// grasps there are grasps tilted by 45° — the only way to stand up a part shorter than the
/// wrist is wide, since the tilt turns into the same tilt at the place; at the middle or at
/// ±50% / ±80% (up to 8 mm short of the end) along the remaining axis, the TCP sits
/// `min(DEFAULT_GRASP_DEPTH_M, reach)` inside the box along the approach, `reach` measured
/// through that point ([`reach_along`]; through the middle of a part thinner than 2 cm there:
/// a lying shaft at its widest, where fingers hold it), so that a long part
/// can be held near the end that ends up on top. Deterministic order.
pub fn grasp_candidates(parts: &[ShapePart]) -> Vec<Pose> {
    let (c, e) = local_aabb(parts);
    let mut out = Vec::new();
    let axes = [DVec3::X, DVec3::Y, DVec3::Z];
    for (i, &ax) in axes.iter().enumerate() {
        // Two unit vectors spanning the plane across the fingers.
        let (u, w) = (axes[(i + 1) % 3], axes[(i + 2) % 3]);
        for sign in [1.0, -1.0] {
            let y_t = ax * sign;
            for k in 0..GRASP_APPROACH_STEPS {
                let t = std::f64::consts::TAU * k as f64 / GRASP_APPROACH_STEPS as f64;
                let a = (u * t.cos() + w * t.sin()).normalize();
                let x_t = y_t.cross(a);
                let along = x_t.abs().dot(e);
                let limit = (along - 0.008).max(0.0);
                let mut offsets: Vec<f64> = Vec::new();
                for f in [0.0, 0.5, -0.5, 0.8, -0.8] {
                    let s = (f * along).clamp(-limit, limit);
                    if !offsets.iter().any(|o| (o - s).abs() < 1e-4) {
                        offsets.push(s);
                    }
                }
                let rot = glam::DQuat::from_mat3(&glam::DMat3::from_cols(x_t, y_t, a)).normalize();
                for s in offsets {
                    let middle = c + x_t * s;
                    let reach = reach_along(a, (x_t * s).abs(), e);
                    let depth = DEFAULT_GRASP_DEPTH_M.min(reach);
                    out.push(Pose::new(middle - a * (reach - depth), rot));
                }
            }
        }
    }
    out
}

/// How far the box of half extents `e` reaches from a point `offset` (absolute, per axis) from
/// its centre along the unit direction `a` (metres): where the approach through that point
/// enters the box. Along an axis it is the box's half extent there; tilted, it is the slice
/// through the grasp point, not the box's far corner (a 45° approach to a lying screw meets its
/// 5 mm shaft, not the corner of a box 24 mm long).
fn reach_along(a: DVec3, offset: DVec3, e: DVec3) -> f64 {
    (0..3)
        .filter(|&j| a[j].abs() > 1e-9)
        .map(|j| ((e[j] - offset[j]).max(0.0)) / a[j].abs())
        .fold(f64::INFINITY, f64::min)
}

/// How far a finger of the simulated parallel gripper stands beyond the part on each side when
/// open to let go of it (metres): its 4 mm pad opened by 3 mm (tandem-sim's
/// `FingerOptions::pad_thickness_m` and `FINGER_CLEARANCE_M`). The tool's finger capsules,
/// fixed at one opening, stand inside a part wider than they are apart.
pub const FINGER_SPAN_BEYOND_PART_M: f64 = 0.007;

/// How far the simulated fingers reach past the TCP along the tool axis (metres; tandem-sim's
/// `FINGER_TIP_BEYOND_TCP_M`).
pub const FINGER_TIP_BEYOND_TCP_M: f64 = 0.001;

/// The gripper's real fingers at a grasp, for choosing among grasps (see
/// `FingerPads::clear_of`): where they close on the part, not where the tool's fixed capsules
/// are.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FingerPads {
    /// Half the largest opening (metres).
    pub half_opening_m: f64,
    /// The pads' extent along the tool axis in the TCP frame (metres, from, to; z points into
    /// the part).
    pub z_m: (f64, f64),
    /// The pads' half width along their faces (metres): the finger capsule's radius, 7 mm,
    /// at least the simulated pad's 5 mm.
    pub half_width_m: f64,
}

impl FingerPads {
    /// The fingers of `robot`'s tool (`None`: no two finger capsules or no opening).
    pub fn of_robot(robot: &RobotModel) -> Option<Self> {
        let tool = &robot.tool;
        let fingers: Vec<_> = tool.capsules.iter().filter(|c| c.finger).collect();
        let c = fingers.first()?;
        if fingers.len() != 2 || tool.max_opening_m.is_nan() || tool.max_opening_m <= 0.0 {
            return None;
        }
        let top = c.a().z.min(c.b().z) - c.radius_m - tool.tcp_offset_m;
        Some(FingerPads {
            half_opening_m: tool.max_opening_m / 2.0,
            z_m: (top, FINGER_TIP_BEYOND_TCP_M),
            half_width_m: c.radius_m,
        })
    }

    /// Whether the gripper opens wide enough for the part at grasp `grasp` (TCP in the object
    /// frame): the fingers close symmetrically about the tool axis, so the farther side plus
    /// 1 mm must be within half the opening.
    pub fn fit(&self, parts: &[ShapePart], grasp: &Pose) -> bool {
        let (a, b) = finger_reach_m(parts, &grasp.inverse());
        a.max(b) + 0.001 <= self.half_opening_m
    }

    /// The two open fingers at grasp `grasp` of an object at `object_pose`, as capsules in the
    /// world (two per finger, across its width): from the part's surface to
    /// [`FINGER_SPAN_BEYOND_PART_M`] beyond it.
    pub fn capsules_world(
        &self,
        parts: &[ShapePart],
        grasp: &Pose,
        object_pose: &Pose,
    ) -> Vec<(DVec3, DVec3, f64)> {
        let (a, b) = finger_reach_m(parts, &grasp.inverse());
        let r = FINGER_SPAN_BEYOND_PART_M / 2.0;
        let tcp = object_pose.mul_pose(grasp);
        let mut out = Vec::new();
        for y in [a + r, -(b + r)] {
            for x in [-self.half_width_m + r, self.half_width_m - r] {
                let p = |z: f64| tcp.transform_point(DVec3::new(x, y, z));
                out.push((p(self.z_m.0 + r), p(self.z_m.1 - r), r));
            }
        }
        out
    }
}
