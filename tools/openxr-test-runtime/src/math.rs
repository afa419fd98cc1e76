//! Pose arithmetic on the session file's `f32` poses (quaternions `[x, y, z, w]`) and the
//! conversions to and from OpenXR's `XrPosef`.

use super::*;

pub(crate) fn qmul(a: [f32; 4], b: [f32; 4]) -> [f32; 4] {
    let [ax, ay, az, aw] = a;
    let [bx, by, bz, bw] = b;
    [
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    ]
}

pub(crate) fn qrot(q: [f32; 4], v: [f32; 3]) -> [f32; 3] {
    let r = qmul(qmul(q, [v[0], v[1], v[2], 0.0]), [-q[0], -q[1], -q[2], q[3]]);
    [r[0], r[1], r[2]]
}

pub(crate) fn compose(a: &PoseF32, b: &PoseF32) -> PoseF32 {
    let t = qrot(a.orientation, b.position);
    PoseF32 {
        position: [a.position[0] + t[0], a.position[1] + t[1], a.position[2] + t[2]],
        orientation: qmul(a.orientation, b.orientation),
    }
}

pub(crate) fn inverse(a: &PoseF32) -> PoseF32 {
    let q = [-a.orientation[0], -a.orientation[1], -a.orientation[2], a.orientation[3]];
    let t = qrot(q, a.position);
    PoseF32 { position: [-t[0], -t[1], -t[2]], orientation: q }
}

pub(crate) fn to_posef(p: &PoseF32) -> xr::Posef {
    xr::Posef {
        orientation: xr::Quaternionf { x: p.orientation[0], y: p.orientation[1], z: p.orientation[2], w: p.orientation[3] },
        position: xr::Vector3f { x: p.position[0], y: p.position[1], z: p.position[2] },
    }
}

pub(crate) fn from_posef(p: &xr::Posef) -> PoseF32 {
    PoseF32 {
        position: [p.position.x, p.position.y, p.position.z],
        orientation: [p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w],
    }
}

pub(crate) fn is_identity(p: &PoseF32) -> bool {
    *p == PoseF32::IDENTITY
}
