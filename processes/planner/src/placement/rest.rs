//! Gravity for root relative groups: the resting poses of a rigid set of parts on a plane (the
//! faces of its convex hull over which its centre of mass lies), and the choice of the one a
//! group is placed in.
//!
//! A group authored standing on a face of its hull (its lowest face within
//! [`AUTHORED_TILT_MAX_RAD`] of horizontal) keeps its authored tilt exactly: its parts stand on
//! the table and on each other as the person built them (a gear train stands on its shafts
//! even where the set as one rigid block would rest on a wider face). One authored tilted (held
//! at an angle in XR, or on its side) is turned onto the stable resting face nearest to its
//! authored orientation, about its centre of mass, before placement: as MuJoCo would let it
//! settle; the planner then regrasps its parts as needed.

use glam::{DQuat, DVec2, DVec3, Vec3};
use tandem_journal::Pose;
use tandem_robot::problem::{GroupMode, PlanningProblem, ProblemIndex};
use tandem_robot::shape::{Shape, ShapePart};

use crate::outline::{convex_hull, hull_points};

/// A group whose lowest hull face is within this angle (5°) of horizontal rests as authored:
/// what a person can tell from level by eye in XR.
pub const AUTHORED_TILT_MAX_RAD: f64 = 0.0873;

/// The smallest distance (metres) of the centre of mass's projection from the edge of a face
/// for the face to count as a stable resting face.
pub const STABLE_MARGIN_MIN_M: f64 = 0.002;

/// A stable resting pose of a rigid set of parts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RestingPose {
    /// The rotation (world frame) that turns the set from its given pose onto this face.
    pub rotation: DQuat,
    /// How far that rotation turns (radians).
    pub tilt_rad: f64,
    /// Distance of the centre of mass's projection from the face's edge (metres): how far it
    /// is from tipping.
    pub margin_m: f64,
}

/// The part's hull points ([`hull_points`]) in the world at `pose` appended to `out`, and the
/// part's volume and centre.
fn part_points(part: &ShapePart, pose: &Pose, out: &mut Vec<DVec3>) -> (f64, DVec3) {
    let w = pose.mul_pose(&part.pose);
    let first = out.len();
    hull_points(part, pose, out);
    let centre = match &part.shape {
        // A convex mesh's vertex mean (its frame need not be at its centre).
        Shape::ConvexMesh { .. } if out.len() > first => {
            out[first..].iter().sum::<DVec3>() / (out.len() - first) as f64
        }
        _ => w.translation,
    };
    (part.shape.volume_m3(), centre)
}

/// The stable resting poses of the parts of `objects` (parts and world pose each), uniform
/// density, sorted by how far they turn the set from its given pose (least first). Empty if
/// the set has no volume.
pub fn resting_poses(objects: &[(&[ShapePart], Pose)]) -> Vec<RestingPose> {
    hull_faces(objects).into_iter().filter(|f| f.margin_m >= STABLE_MARGIN_MIN_M).collect()
}

/// Every face of the set's convex hull as a [`RestingPose`] (its margin negative where the
/// centre of mass lies outside it), least tilt first.
fn hull_faces(objects: &[(&[ShapePart], Pose)]) -> Vec<RestingPose> {
    let (pts, com, mass) = points_and_centre(objects);
    if mass <= 0.0 || pts.len() < 4 {
        return Vec::new();
    }
    // Relative to the centre of mass, in f32 for parry's hull (micrometres at these sizes).
    let rel: Vec<Vec3> = pts.iter().map(|p| (*p - com).as_vec3()).collect();
    let Ok((verts, tris)) = parry3d::transformation::try_convex_hull(&rel) else {
        return Vec::new();
    };
    let verts: Vec<DVec3> = verts.iter().map(|v| v.as_dvec3()).collect();
    // Faces: the hull's triangles grouped by plane (normal and offset).
    let mut planes: Vec<(DVec3, f64)> = Vec::new();
    for t in &tris {
        let [a, b, c] = t.map(|i| verts[i as usize]);
        let n = (b - a).cross(c - a);
        if n.length() < 1e-12 {
            continue;
        }
        // Outward: the centre of mass (the origin) lies inside the hull.
        let (n, d) = {
            let n = n.normalize();
            let d = n.dot(a);
            if d < 0.0 {
                (-n, -d)
            } else {
                (n, d)
            }
        };
        if !planes.iter().any(|(m, e)| m.dot(n) > 1.0 - 1e-6 && (e - d).abs() < 1e-5) {
            planes.push((n, d));
        }
    }
    let mut out = Vec::new();
    for (n, d) in planes {
        // The face's vertices in a basis of its plane; the centre of mass (the origin) projects
        // to the plane's origin (0, 0).
        let u = n.any_orthonormal_vector();
        let w = n.cross(u);
        let face: Vec<DVec2> = verts
            .iter()
            .filter(|v| (n.dot(**v) - d).abs() < 1e-5)
            .map(|v| DVec2::new(v.dot(u), v.dot(w)))
            .collect();
        let poly = convex_hull(&face);
        if poly.len() < 3 {
            continue;
        }
        let k = poly.len();
        let margin_m = (0..k)
            .map(|i| {
                let (p, q) = (poly[i], poly[(i + 1) % k]);
                let e = (q - p).normalize_or_zero();
                // Counter-clockwise: the inside is to the left of each edge.
                e.perp_dot(-p)
            })
            .fold(f64::INFINITY, f64::min);
        let rotation = DQuat::from_rotation_arc(n, DVec3::NEG_Z);
        out.push(RestingPose { rotation, tilt_rad: n.dot(DVec3::NEG_Z).clamp(-1.0, 1.0).acos(), margin_m });
    }
    out.sort_by(|a, b| a.tilt_rad.total_cmp(&b.tilt_rad));
    out
}

/// The rotation each group is turned by before placement (identity for all but root relative
/// groups authored off a resting face), and `problem` with its objects' authored poses turned
/// accordingly about each such group's centre of mass.
pub fn rest_root_groups(problem: &PlanningProblem, ix: &ProblemIndex) -> (PlanningProblem, Vec<DQuat>) {
    let mut rested = problem.clone();
    let mut tilt = vec![DQuat::IDENTITY; problem.groups.len()];
    for &g in &ix.topological {
        if ix.parent[g].is_some() || problem.groups[g].mode != GroupMode::Relative {
            continue;
        }
        let objs = ix.subtree_objects(g);
        let set: Vec<(&[ShapePart], Pose)> =
            objs.iter().map(|&o| (problem.objects[o].parts.as_slice(), problem.objects[o].authored_pose)).collect();
        if hull_faces(&set).first().is_none_or(|f| f.tilt_rad <= AUTHORED_TILT_MAX_RAD) {
            continue;
        }
        // The nearest resting face on which every part, not only the set, stands: the parts are
        // separate bodies, each held up by the table or the parts under it.
        let Some(best) = resting_poses(&set)
            .into_iter()
            .find(|r| parts_supported(&set, r.rotation))
        else {
            continue;
        };
        let com = centre_of_mass(&set);
        for &o in &objs {
            let p = &mut rested.objects[o].authored_pose;
            *p = Pose::new(com + best.rotation * (p.translation - com), (best.rotation * p.rotation).normalize());
        }
        tilt[g] = best.rotation;
    }
    // Nested groups turn with their root.
    for &g in &ix.topological {
        if let Some(pg) = ix.parent[g] {
            tilt[g] = tilt[pg];
        }
    }
    (rested, tilt)
}

/// The tolerance (metres) within which a part's bottom meets the table or another part's top.
const CONTACT_TOLERANCE_M: f64 = 1e-4;

/// The part points of each object of `objects` turned by `rotation` and lowered onto z = 0.
fn turned_points(objects: &[(&[ShapePart], Pose)], rotation: DQuat) -> (Vec<Vec<DVec3>>, Vec<DVec3>) {
    let mut per = Vec::new();
    let mut coms = Vec::new();
    for (parts, pose) in objects {
        let turned = Pose::new(rotation * pose.translation, (rotation * pose.rotation).normalize());
        let (pts, com, _) = points_and_centre(&[(parts, turned)]);
        per.push(pts);
        coms.push(com);
    }
    let zmin = per.iter().flatten().map(|p| p.z).fold(f64::INFINITY, f64::min);
    for p in per.iter_mut().flatten() {
        p.z -= zmin;
    }
    for c in &mut coms {
        c.z -= zmin;
    }
    (per, coms)
}

/// The convex intersection of two convex polygons (counter-clockwise): `a` clipped by each
/// edge of `b` (Sutherland–Hodgman).
fn clip(a: &[DVec2], b: &[DVec2]) -> Vec<DVec2> {
    let mut out = a.to_vec();
    let n = b.len();
    for i in 0..n {
        let (p, q) = (b[i], b[(i + 1) % n]);
        let inside = |x: DVec2| (q - p).perp_dot(x - p) >= -1e-12;
        let input = std::mem::take(&mut out);
        let m = input.len();
        for j in 0..m {
            let (c, d) = (input[j], input[(j + 1) % m]);
            if inside(c) {
                out.push(c);
            }
            if inside(c) != inside(d) {
                let (ec, ed) = ((q - p).perp_dot(c - p), (q - p).perp_dot(d - p));
                out.push(c + (d - c) * (ec / (ec - ed)));
            }
        }
        if out.is_empty() {
            break;
        }
    }
    out
}

/// Whether, with the set turned by `rotation` and resting on z = 0, every part's centre of
/// mass lies over the region where it touches the table or the tops of the parts under it.
pub fn parts_supported(objects: &[(&[ShapePart], Pose)], rotation: DQuat) -> bool {
    let (pts, coms) = turned_points(objects, rotation);
    let face = |p: &[DVec3], z: f64| -> Vec<DVec2> {
        convex_hull(&p.iter().filter(|v| (v.z - z).abs() < CONTACT_TOLERANCE_M).map(|v| v.truncate()).collect::<Vec<_>>())
    };
    (0..pts.len()).all(|k| {
        let bottom_z = pts[k].iter().map(|p| p.z).fold(f64::INFINITY, f64::min);
        let bottom = face(&pts[k], bottom_z);
        let mut contact: Vec<DVec2> = Vec::new();
        if bottom_z < CONTACT_TOLERANCE_M {
            contact.extend(&bottom);
        }
        for (j, other) in pts.iter().enumerate() {
            let top_z = other.iter().map(|p| p.z).fold(f64::NEG_INFINITY, f64::max);
            if j != k && (top_z - bottom_z).abs() < CONTACT_TOLERANCE_M && bottom.len() >= 3 {
                let top = face(other, top_z);
                if top.len() >= 3 {
                    contact.extend(clip(&bottom, &top));
                }
            }
        }
        let support = convex_hull(&contact);
        support.len() >= 3 && crate::outline::contains(&support, coms[k].truncate())
    })
}

/// The hull points of a set of parts, its centre of mass (uniform density; the origin for a set
/// without volume) and its volume.
fn points_and_centre(objects: &[(&[ShapePart], Pose)]) -> (Vec<DVec3>, DVec3, f64) {
    let (mut pts, mut mass, mut moment) = (Vec::new(), 0.0, DVec3::ZERO);
    for (parts, pose) in objects {
        for part in *parts {
            let (v, c) = part_points(part, pose, &mut pts);
            mass += v;
            moment += v * c;
        }
    }
    let com = if mass > 0.0 { moment / mass } else { DVec3::ZERO };
    (pts, com, mass)
}

/// The centre of mass of a set of parts (uniform density).
fn centre_of_mass(objects: &[(&[ShapePart], Pose)]) -> DVec3 {
    points_and_centre(objects).1
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn boxed(h: DVec3) -> Vec<ShapePart> {
        vec![ShapePart::at_origin(Shape::Box { half_extents_m: h })]
    }

    #[test]
    fn a_box_rests_on_each_of_its_six_faces_and_a_tilted_one_on_the_nearest() {
        let parts = boxed(DVec3::new(0.05, 0.02, 0.01));
        let flat = resting_poses(&[(&parts, Pose::IDENTITY)]);
        assert_eq!(flat.len(), 6);
        assert!(flat[0].tilt_rad < 1e-6, "{:?}", flat[0]);
        assert!((flat[0].margin_m - 0.02).abs() < 1e-6, "the narrow half width: {:?}", flat[0]);
        // Tilted 70° about x: the face that is now nearest to down is its side (20° away).
        let tilted = Pose::new(DVec3::ZERO, DQuat::from_rotation_x(70f64.to_radians()));
        let r = resting_poses(&[(&parts, tilted)]);
        assert!((r[0].tilt_rad - 20f64.to_radians()).abs() < 1e-5, "{:?}", r[0]);
        let turned = r[0].rotation * tilted.rotation;
        // The box's y axis (its 4 cm side) is vertical now: it lies on its 10 × 2 cm side.
        assert!((turned * DVec3::Y).z.abs() > 1.0 - 1e-9, "{turned:?}");
    }

    #[test]
    fn a_face_under_which_the_centre_of_mass_does_not_lie_is_not_a_resting_face() {
        // An L: a 20 × 4 × 1 cm bar with a 2 × 4 × 10 cm post on one end.
        let bar = ShapePart::at_origin(Shape::Box { half_extents_m: DVec3::new(0.1, 0.02, 0.005) });
        let post = ShapePart {
            shape: Shape::Box { half_extents_m: DVec3::new(0.01, 0.02, 0.05) },
            pose: Pose::from_translation(DVec3::new(0.09, 0.0, 0.055)),
        };
        let parts = vec![bar, post];
        let r = resting_poses(&[(&parts, Pose::IDENTITY)]);
        assert!(r[0].tilt_rad < 1e-6, "it rests as built");
        for pose in &r {
            assert!(pose.margin_m >= STABLE_MARGIN_MIN_M);
        }
        // Each listed face really holds the centre of mass over it: turned onto it, the centre
        // of mass lies inside the lowest points' xy hull.
        let com = centre_of_mass(&[(&parts, Pose::IDENTITY)]);
        for pose in &r {
            let mut pts = Vec::new();
            for part in &parts {
                part_points(part, &Pose::new(DVec3::ZERO, pose.rotation), &mut pts);
            }
            let zmin = pts.iter().map(|p| p.z).fold(f64::INFINITY, f64::min);
            let foot: Vec<DVec2> = pts.iter().filter(|p| p.z < zmin + 1e-6).map(|p| p.truncate()).collect();
            let c = (pose.rotation * com).truncate();
            assert!(crate::outline::contains(&convex_hull(&foot), c), "{pose:?}");
        }
        // The centre of mass (4.5, 0, 2.75) cm does not lie over the bar's free end face
        // (x = −10 cm, 1 cm high) nor over the post's top (x from 8 to 10 cm): neither is a
        // resting face; the post's outer side and the two long sides are.
        let normals: Vec<DVec3> = r.iter().map(|p| p.rotation.inverse() * DVec3::NEG_Z).collect();
        let has = |n: DVec3| normals.iter().any(|m| m.dot(n) > 1.0 - 1e-6);
        assert!(!has(DVec3::NEG_X) && !has(DVec3::Z), "{normals:?}");
        assert!(has(DVec3::X) && has(DVec3::Y) && has(DVec3::NEG_Y) && has(DVec3::NEG_Z), "{normals:?}");
    }

    #[test]
    fn a_resting_face_on_which_a_part_would_tip_off_another_is_passed_over() {
        // A 12 × 4 × 2 cm bar and a 4 × 4 × 4 cm cube beside it, touching, tilted 70° about x:
        // the nearest resting face of the set is the bar's side with the cube on top, but the
        // cube's centre of mass then lies over the edge of the bar's 2 cm face: it would tip.
        let bar = boxed(DVec3::new(0.06, 0.02, 0.01));
        let cube = boxed(DVec3::splat(0.02));
        let tilt = DQuat::from_rotation_x(70f64.to_radians());
        let at = |p: DVec3| Pose::new(tilt * p, tilt);
        let set: Vec<(&[ShapePart], Pose)> =
            vec![(&bar, at(DVec3::new(0.0, 0.0, 0.01))), (&cube, at(DVec3::new(0.0, 0.04, 0.02)))];
        let faces = resting_poses(&set);
        assert!((faces[0].tilt_rad - 20f64.to_radians()).abs() < 1e-5, "{:?}", faces[0]);
        assert!(!parts_supported(&set, faces[0].rotation), "the cube would stand on the bar's edge");
        // Flat on the table (70° back) both stand.
        let back = faces
            .iter()
            .find(|f| (f.tilt_rad - 70f64.to_radians()).abs() < 1e-5)
            .expect("the bottom face, 70° back");
        assert!(parts_supported(&set, back.rotation));
        // Two bars alike stack on their sides.
        let set2: Vec<(&[ShapePart], Pose)> =
            vec![(&bar, at(DVec3::new(0.0, 0.0, 0.01))), (&bar, at(DVec3::new(0.0, 0.04, 0.01)))];
        let f2 = resting_poses(&set2);
        assert!(parts_supported(&set2, f2[0].rotation));
    }
}
