//! What the operator sees, as a pure core ([`DrawList`]) and a wgpu renderer ([`gpu`]) that
//! draws it in stereo offscreen and writes PNG frames.
//!
//! The draw list holds: the objects (at their preview pose while held; tinted yellow while
//! held or hovered, red when flagged as lying inside a hull they do not belong to), the
//! *visible* hulls (the grammar's visibility rule: outermost ones, children while a controller
//! is inside the parent) — relative groups as translucent orange surfaces, absolute groups as
//! blue wireframes (brighter while hovered or gripped) — the controller rays (green while they
//! would select something), and a red marker at a controller that has a refusal to show.
//! Refusal *text* is not drawn (no text rendering is built); the marker stands for it.

#[cfg(feature = "device")]
pub mod gpu;
#[cfg(feature = "device")]
pub mod headset;
#[cfg(feature = "device")]
pub mod live;
#[cfg(feature = "device")]
pub mod mirror;

use std::collections::BTreeMap;

use glam::{DVec3, Mat4, Vec3};
use tandem_journal::{GroupId, Mode, Pose, State};

use tandem_journal::frame::ControllerFrame;
use crate::geometry::SceneGeometry;
use crate::grammar::{FrameOutput, HeldView, PreviewTarget};
use crate::Hand;

/// A lit mesh vertex.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct MeshVertex {
    /// World position (metres, z up).
    pub pos: [f32; 3],
    /// Face normal.
    pub normal: [f32; 3],
    /// Linear RGBA.
    pub color: [f32; 4],
}

/// An unlit line vertex.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct LineVertex {
    /// World position.
    pub pos: [f32; 3],
    /// Linear RGBA.
    pub color: [f32; 4],
}

/// Everything to draw for one frame, in world space.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct DrawList {
    /// Opaque triangles (objects, markers).
    pub opaque: Vec<MeshVertex>,
    /// Translucent triangles (relative hulls), drawn after the opaque ones, far to near.
    pub translucent: Vec<MeshVertex>,
    /// Line segments (absolute hulls, rays), pairs of vertices.
    pub lines: Vec<LineVertex>,
    /// The hulls drawn: (group, relative?).
    pub hulls: Vec<(GroupId, bool)>,
}

/// Relative hulls: translucent orange.
pub const RELATIVE_RGBA: [f32; 4] = [1.0, 0.45, 0.05, 0.30];
/// Absolute hulls: blue wireframe.
pub const ABSOLUTE_RGBA: [f32; 4] = [0.10, 0.35, 1.0, 1.0];
const HIGHLIGHT_RGB: [f32; 3] = [1.0, 0.85, 0.1];
const FLAG_RGB: [f32; 3] = [0.9, 0.1, 0.1];
const RAY_RGBA: [f32; 4] = [0.9, 0.9, 0.9, 1.0];
const RAY_HIT_RGBA: [f32; 4] = [0.1, 0.9, 0.2, 1.0];
const RAY_LENGTH_M: f64 = 0.8;

fn palette(k: usize) -> [f32; 3] {
    const P: [[f32; 3]; 6] =
        [[0.55, 0.57, 0.60], [0.62, 0.50, 0.38], [0.45, 0.55, 0.45], [0.60, 0.45, 0.55], [0.45, 0.50, 0.62], [0.62, 0.60, 0.45]];
    P[k % P.len()]
}

fn v3(p: DVec3) -> [f32; 3] {
    [p.x as f32, p.y as f32, p.z as f32]
}

fn push_triangle(out: &mut Vec<MeshVertex>, a: DVec3, b: DVec3, c: DVec3, color: [f32; 4]) {
    let n = (b - a).cross(c - a).normalize_or_zero();
    for p in [a, b, c] {
        out.push(MeshVertex { pos: v3(p), normal: v3(n), color });
    }
}

fn push_line(out: &mut Vec<LineVertex>, a: DVec3, b: DVec3, color: [f32; 4]) {
    out.push(LineVertex { pos: v3(a), color });
    out.push(LineVertex { pos: v3(b), color });
}

/// A small octahedron (markers).
fn push_marker(out: &mut Vec<MeshVertex>, c: DVec3, r: f64, color: [f32; 4]) {
    let axes = [DVec3::X, DVec3::NEG_X, DVec3::Y, DVec3::NEG_Y, DVec3::Z, DVec3::NEG_Z];
    for &(i, j) in &[(0, 2), (2, 1), (1, 3), (3, 0)] {
        for &k in &[4, 5] {
            let (a, b) = if k == 4 { (i, j) } else { (j, i) };
            push_triangle(out, c + axes[a] * r, c + axes[b] * r, c + axes[k] * r, color);
        }
    }
}

/// The pose each group and object is drawn at: the state's, or a preview's while held.
fn drawn_object_poses(state: &State, out: &FrameOutput) -> Vec<Pose> {
    let mut poses: Vec<Pose> = state.objects().iter().map(|o| o.pose).collect();
    for p in &out.previews {
        match &p.target {
            PreviewTarget::Object { name } => {
                if let Some(k) = state.object_index(name) {
                    poses[k as usize] = p.pose;
                }
            }
            PreviewTarget::Group { group } => {
                // the preview is the group's new pose; members move rigidly with it
                let Some(g) = state.group(*group) else { continue };
                let delta = p.pose.mul_pose(&g.pose.inverse());
                for (k, o) in state.objects().iter().enumerate() {
                    if o.group.is_some_and(|m| state.is_ancestor_or_self(*group, m)) {
                        poses[k] = delta.mul_pose(&o.pose);
                    }
                }
            }
        }
    }
    poses
}

/// Edges of a triangulated convex hull, without the diagonals inside flat facets.
fn hull_edges(vertices: &[DVec3], faces: &[[u32; 3]]) -> Vec<(u32, u32)> {
    let normal = |f: &[u32; 3]| {
        let [a, b, c] = f.map(|i| vertices[i as usize]);
        (b - a).cross(c - a).normalize_or_zero()
    };
    let mut edge_faces: BTreeMap<(u32, u32), Vec<usize>> = BTreeMap::new();
    for (k, f) in faces.iter().enumerate() {
        for (a, b) in [(f[0], f[1]), (f[1], f[2]), (f[2], f[0])] {
            edge_faces.entry((a.min(b), a.max(b))).or_default().push(k);
        }
    }
    edge_faces
        .into_iter()
        .filter(|(_, fs)| match fs.as_slice() {
            [a, b] => normal(&faces[*a]).dot(normal(&faces[*b])) < 0.9999,
            _ => true,
        })
        .map(|(e, _)| e)
        .collect()
}

/// Builds the draw list of one frame: its hulls are those the grammar used for it
/// (`out.hulls`: the state's group hulls, or the preview of a grab).
pub fn draw_list(geometry: &SceneGeometry, state: &State, out: &FrameOutput, frame: &ControllerFrame) -> DrawList {
    let drawn = out.hulls.drawn();
    let hull_of = |g: &GroupId| drawn.hulls.get(&g.0).map(|h| h.hull.as_ref());
    let mut d = DrawList::default();
    let poses = drawn_object_poses(state, out);
    let mut highlighted = vec![false; geometry.shapes.len()];
    for h in Hand::BOTH {
        if let HeldView::Object { name } = &out.held[h.index()] {
            if let Some(k) = state.object_index(name) {
                highlighted[k as usize] = true;
            }
        }
        if let Some(name) = &out.hover[h.index()].object {
            if let Some(k) = state.object_index(name) {
                highlighted[k as usize] = true;
            }
        }
    }
    let flagged: Vec<usize> = out.flagged_objects.iter().filter_map(|f| state.object_index(&f.object)).map(|k| k as usize).collect();
    for (k, shape) in geometry.shapes.iter().enumerate() {
        let rgb = if flagged.contains(&k) {
            FLAG_RGB
        } else if highlighted[k] {
            HIGHLIGHT_RGB
        } else {
            palette(k)
        };
        let color = [rgb[0], rgb[1], rgb[2], 1.0];
        let pose = poses[k];
        for t in &shape.triangles {
            let [a, b, c] = t.map(|i| pose.transform_point(shape.vertices[i as usize]));
            push_triangle(&mut d.opaque, a, b, c, color);
        }
    }
    // hulls: far to near from the head, so translucent layers blend in order
    let head = frame.head.translation;
    let mut hulls: Vec<(f64, GroupId)> = out
        .visible_hulls
        .iter()
        .filter_map(|g| {
            hull_of(g).map(|h| {
                let centre = h.vertices.iter().copied().sum::<DVec3>() / h.vertices.len().max(1) as f64;
                (-(centre - head).length(), *g)
            })
        })
        .collect();
    hulls.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    let active: Vec<GroupId> = Hand::BOTH
        .iter()
        .filter_map(|h| match &out.held[h.index()] {
            HeldView::Hull { group } => Some(*group),
            _ => out.hover[h.index()].hull,
        })
        .collect();
    for (_, g) in hulls {
        let (Some(hull), Some(group)) = (hull_of(&g), state.group(g)) else { continue };
        let bright = active.contains(&g);
        match group.mode {
            Mode::Relative => {
                let mut color = RELATIVE_RGBA;
                if bright {
                    color[3] = 0.45;
                }
                for f in &hull.faces {
                    let [a, b, cc] = f.map(|i| hull.vertices[i as usize]);
                    push_triangle(&mut d.translucent, a, b, cc, color);
                }
                d.hulls.push((g, true));
            }
            Mode::Absolute => {
                let color = if bright { [0.3, 0.55, 1.0, 1.0] } else { ABSOLUTE_RGBA };
                for (a, b) in hull_edges(&hull.vertices, &hull.faces) {
                    push_line(&mut d.lines, hull.vertices[a as usize], hull.vertices[b as usize], color);
                }
                d.hulls.push((g, false));
            }
        }
    }
    for h in Hand::BOTH {
        let hf = frame.hand(h);
        if hf.tracking.aim {
            let hit = out.hover[h.index()].object.is_some() || out.hover[h.index()].hull.is_some();
            let o = hf.ray_origin();
            push_line(&mut d.lines, o, o + hf.ray_direction() * RAY_LENGTH_M, if hit { RAY_HIT_RGBA } else { RAY_RGBA });
        }
        if hf.tracking.grip {
            let refused = out.feedback.iter().any(|f| f.hand == h);
            let color = if refused { [FLAG_RGB[0], FLAG_RGB[1], FLAG_RGB[2], 1.0] } else { [0.85, 0.85, 0.9, 1.0] };
            push_marker(&mut d.opaque, hf.grip.translation, if refused { 0.02 } else { 0.012 }, color);
        }
    }
    d
}

/// The colour of the mark of a state drawn while the link to the robot host is down.
pub const LINK_DOWN_RGBA: [f32; 4] = [1.0, 0.25, 0.1, 1.0];
/// How far in front of the head the link-down mark is drawn (metres).
pub const LINK_DOWN_DISTANCE_M: f64 = 0.8;

/// Marks the drawn state as the last one before the link to the robot host went down: two
/// nested rectangles (0.5 m × 0.3 m and inset 2 cm) and a cross through a small square at the
/// top, [`LINK_DOWN_DISTANCE_M`] in front of `head` (its −z, as OpenXR's view space), facing
/// it: it moves with the head, so the person sees it wherever they look.
pub fn push_link_down(d: &mut DrawList, head: &tandem_journal::Pose) {
    let at = |x: f64, y: f64| head.translation + head.rotation * DVec3::new(x, y, -LINK_DOWN_DISTANCE_M);
    let mut rect = |hx: f64, hy: f64, cx: f64, cy: f64| {
        let c = [at(cx - hx, cy - hy), at(cx + hx, cy - hy), at(cx + hx, cy + hy), at(cx - hx, cy + hy)];
        for k in 0..4 {
            push_line(&mut d.lines, c[k], c[(k + 1) % 4], LINK_DOWN_RGBA);
        }
    };
    rect(0.25, 0.15, 0.0, 0.0);
    rect(0.23, 0.13, 0.0, 0.0);
    rect(0.02, 0.02, 0.0, 0.1);
    push_line(&mut d.lines, at(-0.02, 0.08), at(0.02, 0.12), LINK_DOWN_RGBA);
    push_line(&mut d.lines, at(-0.02, 0.12), at(0.02, 0.08), LINK_DOWN_RGBA);
}

/// A camera for one eye.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EyeView {
    /// Eye position, world.
    pub eye_m: Vec3,
    /// View-projection matrix (wgpu clip space, depth 0..1).
    pub view_proj: Mat4,
}

/// The near and far planes of every eye's projection, metres.
pub const NEAR_FAR_M: [f32; 2] = [0.02, 20.0];

/// The projection of an OpenXR field of view (tangent angles left, right, up, down, radians;
/// left and down negative) for a right-handed eye looking along −z, into wgpu's clip space
/// (y up, depth 0 at the near plane and 1 at the far plane).
pub fn xr_projection(fov_rad: [f32; 4]) -> Mat4 {
    let [l, r, u, d] = fov_rad.map(f32::tan);
    let [n, f] = NEAR_FAR_M;
    Mat4::from_cols(
        glam::Vec4::new(2.0 / (r - l), 0.0, 0.0, 0.0),
        glam::Vec4::new(0.0, 2.0 / (u - d), 0.0, 0.0),
        glam::Vec4::new((r + l) / (r - l), (u + d) / (u - d), f / (n - f), -1.0),
        glam::Vec4::new(0.0, 0.0, n * f / (n - f), 0.0),
    )
}

/// The camera of an OpenXR view: its pose in stage space (OpenXR axes: x right, y up, −z
/// forward) brought into the world by the calibration, and its field of view.
pub fn eye_view_from_xr(calibration: &crate::openxr_space::Calibration, pose_stage: &tandem_session_file::PoseF32, fov_rad: [f32; 4]) -> EyeView {
    let world = calibration.to_world(pose_stage);
    let t = world.translation;
    let q = world.rotation;
    let world_from_eye = glam::DMat4::from_rotation_translation(q, t);
    let view = world_from_eye.inverse().as_mat4();
    EyeView { eye_m: Vec3::from_array(v3(t)), view_proj: xr_projection(fov_rad) * view }
}

/// Interpupillary distance of the stereo views, metres.
pub const IPD_M: f32 = 0.064;

/// The two eyes of a head at `head_m` looking at `target_m` (z up), with a vertical field of
/// view and an aspect ratio per eye.
// glam 0.33 deprecates these constructors in favour of its camera module; they are the same
// right-handed look-at and 0..1-depth perspective wgpu expects
#[allow(deprecated)]
pub fn stereo_look_at(head_m: DVec3, target_m: DVec3, fov_y_rad: f32, aspect: f32) -> [EyeView; 2] {
    let head = Vec3::from_array(v3(head_m));
    let target = Vec3::from_array(v3(target_m));
    let forward = (target - head).normalize_or_zero();
    let right = forward.cross(Vec3::Z).normalize_or_zero();
    let proj = Mat4::perspective_rh(fov_y_rad, aspect, NEAR_FAR_M[0], NEAR_FAR_M[1]);
    [-0.5f32, 0.5].map(|s| {
        let eye = head + right * (s * IPD_M);
        EyeView { eye_m: eye, view_proj: proj * Mat4::look_at_rh(eye, eye + forward, Vec3::Z) }
    })
}

/// One instant of a scripted session, with what the renderer needs.
#[derive(Clone, Debug)]
pub struct Moment {
    /// The frame.
    pub frame: ControllerFrame,
    /// The grammar's output for it.
    pub output: FrameOutput,
    /// The state after the frame's commands.
    pub state: State,
}

/// Plays a script (writing its journal to `journal_path`) and keeps the first frame at or
/// after each time (seconds). Times past the end are not returned.
pub fn script_moments(
    script: &crate::script::Script,
    journal_path: &std::path::Path,
    times_s: &[f64],
) -> Result<Vec<Moment>, crate::session::SessionError> {
    let mut wanted: Vec<(u64, usize)> = times_s.iter().enumerate().map(|(k, t)| ((t.max(0.0) * 1e9).round() as u64, k)).collect();
    wanted.sort();
    let mut found: Vec<Option<Moment>> = vec![None; times_s.len()];
    let mut next = 0;
    crate::session::run_script_with(script, journal_path, crate::GrammarSettings::default(), |rec, out, state| {
        while next < wanted.len() && rec.frame.time_ns >= wanted[next].0 {
            found[wanted[next].1] = Some(Moment { frame: rec.frame, output: out.clone(), state: state.clone() });
            next += 1;
        }
    })?;
    Ok(found.into_iter().flatten().collect())
}

/// The draw list of a moment (the hulls its grammar output used).
pub fn moment_draw_list(geometry: &SceneGeometry, m: &Moment) -> DrawList {
    draw_list(geometry, &m.state, &m.output, &m.frame)
}

/// The draw list and the two eyes of a moment: the head of the frame looking at the centre of
/// the scene's objects.
pub fn frame_view(geometry: &SceneGeometry, m: &Moment, fov_y_rad: f32, aspect: f32) -> (DrawList, [EyeView; 2]) {
    let list = moment_draw_list(geometry, m);
    let objects = m.state.objects();
    let centre = objects.iter().map(|o| o.pose.translation).sum::<DVec3>() / (objects.len().max(1) as f64);
    (list, stereo_look_at(m.frame.head.translation, centre, fov_y_rad, aspect))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_link_down_mark_is_in_front_of_the_head_wherever_it_looks() {
        for yaw in [0.0f64, 1.0, -2.5] {
            let head = tandem_journal::Pose { translation: DVec3::new(0.3, -0.2, 1.4), rotation: glam::DQuat::from_rotation_z(yaw) * glam::DQuat::from_rotation_x(1.2) };
            let mut d = DrawList::default();
            push_link_down(&mut d, &head);
            assert_eq!(d.lines.len(), 2 * (3 * 4 + 2), "three rectangles and a cross");
            assert!(d.lines.iter().all(|v| v.color == LINK_DOWN_RGBA));
            let forward = head.rotation * DVec3::NEG_Z;
            for v in &d.lines {
                let r = DVec3::new(v.pos[0] as f64, v.pos[1] as f64, v.pos[2] as f64) - head.translation;
                assert!((r.dot(forward) - LINK_DOWN_DISTANCE_M).abs() < 1e-5, "{r} is not on the plane in front of the head");
                assert!((r - forward * LINK_DOWN_DISTANCE_M).length() < 0.3, "{r} is outside the mark");
            }
        }
    }

    #[test]
    #[allow(deprecated)]
    fn a_symmetric_xr_projection_is_the_usual_perspective() {
        let (fov_y, aspect) = (0.9f32, 1.25f32);
        let ty = (fov_y / 2.0).tan();
        let tx = ty * aspect;
        let p = xr_projection([-tx.atan(), tx.atan(), ty.atan(), -ty.atan()]);
        let q = Mat4::perspective_rh(fov_y, aspect, NEAR_FAR_M[0], NEAR_FAR_M[1]);
        assert!(p.abs_diff_eq(q, 1e-5), "{p} vs {q}");
    }

    #[test]
    fn an_xr_eye_looks_along_its_minus_z() {
        use crate::openxr_space::Calibration;
        use tandem_session_file::PoseF32;
        // identity stage pose at 1.2 m height: looking along stage −z, i.e. world +y
        let cal = Calibration::default();
        let pose = PoseF32 { position: [0.0, 1.2, 0.0], orientation: [0.0, 0.0, 0.0, 1.0] };
        let e = eye_view_from_xr(&cal, &pose, [-0.5, 0.5, 0.5, -0.5]);
        let ahead = e.eye_m + Vec3::Y * 2.0;
        let c = e.view_proj * ahead.extend(1.0);
        let ndc = c.truncate() / c.w;
        assert!(ndc.x.abs() < 1e-5 && ndc.y.abs() < 1e-5 && ndc.z > 0.0 && ndc.z < 1.0, "{ndc}");
        // world up is screen up; world +x (stage +x) is screen right
        let up = e.view_proj * (ahead + Vec3::Z * 0.1).extend(1.0);
        let right = e.view_proj * (ahead + Vec3::X * 0.1).extend(1.0);
        assert!(up.y / up.w > 0.01 && right.x / right.w > 0.01);
    }
}
