//! Collision shapes, one vocabulary for the planner and the simulator: primitives and convex
//! meshes placed in an owner's frame, and the one mapping from a journal geometry to them
//! ([`parts_of_geometry`]), for planning or for contact.

use std::f64::consts::{PI, TAU};

use glam::DVec3;
use serde::{Deserialize, Serialize};
use tandem_journal::{Aabb, Geometry, Pose};

/// Radial clearance of a gear's bore in the simulator (metres): a sliding fit, so a gear drops
/// onto a shaft of the bore's radius instead of being held on it by contact noise (with no
/// clearance every sector touches the shaft at zero distance and the gear creeps down it for
/// seconds).
pub const GEAR_BORE_CLEARANCE_M: f64 = 3e-4;

/// Number of convex annular sectors a spur gear with a bore is split into for contact (8: half
/// the contacts of 16, and the octagonal bore still fits a shaft of the bore radius).
pub const GEAR_SECTORS: usize = 8;

/// A collision shape in its part frame; cylinders and capsules run along z.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Shape {
    /// A box.
    Box {
        /// Half extents (metres).
        half_extents_m: DVec3,
    },
    /// A cylinder along z.
    Cylinder {
        /// Radius (metres).
        radius_m: f64,
        /// Half of the height (metres).
        half_height_m: f64,
    },
    /// A sphere.
    Sphere {
        /// Radius (metres).
        radius_m: f64,
    },
    /// A capsule along z: a segment of length `2 * half_height_m` swept by `radius_m`.
    Capsule {
        /// Radius (metres).
        radius_m: f64,
        /// Half of the segment length (metres).
        half_height_m: f64,
    },
    /// The convex hull of a point set (the simulator's contact shape of a mesh or a gear
    /// sector; MuJoCo computes the hull).
    ConvexMesh {
        /// Vertices in the part frame (metres).
        vertices_m: Vec<DVec3>,
        /// Volume of the solid the hull stands for (cubic metres), used to share the mass.
        volume_m3: f64,
    },
}

impl Shape {
    /// Support function in the shape's own frame: the largest `d · x` over its points.
    pub fn support_m(&self, d: DVec3) -> f64 {
        match self {
            Shape::Box { half_extents_m: h } => d.abs().dot(*h),
            Shape::Cylinder {
                radius_m,
                half_height_m,
            } => radius_m * d.truncate().length() + half_height_m * d.z.abs(),
            Shape::Sphere { radius_m } => radius_m * d.length(),
            Shape::Capsule {
                radius_m,
                half_height_m,
            } => radius_m * d.length() + half_height_m * d.z.abs(),
            Shape::ConvexMesh { vertices_m, .. } => vertices_m
                .iter()
                .map(|v| d.dot(*v))
                .fold(f64::NEG_INFINITY, f64::max),
        }
    }

    /// Volume (cubic metres).
    pub fn volume_m3(&self) -> f64 {
        match self {
            Shape::Box { half_extents_m: h } => 8.0 * h.x * h.y * h.z,
            Shape::Cylinder {
                radius_m,
                half_height_m,
            } => PI * radius_m * radius_m * 2.0 * half_height_m,
            Shape::Sphere { radius_m } => 4.0 / 3.0 * PI * radius_m.powi(3),
            Shape::Capsule {
                radius_m,
                half_height_m,
            } => PI * radius_m * radius_m * (2.0 * half_height_m + 4.0 / 3.0 * radius_m),
            Shape::ConvexMesh { volume_m3, .. } => *volume_m3,
        }
    }

    /// Every dimension finite and positive (a convex mesh: at least 4 finite vertices and a
    /// positive volume).
    pub fn is_valid(&self) -> bool {
        let pos = |v: f64| v.is_finite() && v > 0.0;
        match self {
            Shape::Box { half_extents_m: h } => pos(h.x) && pos(h.y) && pos(h.z),
            Shape::Cylinder {
                radius_m,
                half_height_m,
            }
            | Shape::Capsule {
                radius_m,
                half_height_m,
            } => pos(*radius_m) && pos(*half_height_m),
            Shape::Sphere { radius_m } => pos(*radius_m),
            Shape::ConvexMesh {
                vertices_m,
                volume_m3,
            } => {
                vertices_m.len() >= 4 && vertices_m.iter().all(|v| v.is_finite()) && pos(*volume_m3)
            }
        }
    }

    /// Half extents of the axis-aligned box centred on the part frame that contains the shape.
    pub fn local_half_extents_m(&self) -> DVec3 {
        match self {
            Shape::Box { half_extents_m } => *half_extents_m,
            Shape::Cylinder {
                radius_m,
                half_height_m,
            } => DVec3::new(*radius_m, *radius_m, *half_height_m),
            Shape::Sphere { radius_m } => DVec3::splat(*radius_m),
            Shape::Capsule {
                radius_m,
                half_height_m,
            } => DVec3::new(*radius_m, *radius_m, half_height_m + radius_m),
            Shape::ConvexMesh { vertices_m, .. } => {
                vertices_m.iter().fold(DVec3::ZERO, |e, v| e.max(v.abs()))
            }
        }
    }
}

/// A shape placed in its owner's (an object's or an obstacle's) frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ShapePart {
    /// The shape.
    pub shape: Shape,
    /// Its pose in the owner's frame.
    #[serde(default)]
    pub pose: Pose,
}

impl ShapePart {
    /// A shape at the owner's origin.
    pub fn at_origin(shape: Shape) -> Self {
        ShapePart {
            shape,
            pose: Pose::IDENTITY,
        }
    }
}

/// How far a part reaches from a parallel gripper's axis along the tool's +y and −y (the
/// finger axis; metres): the support of `parts` (object frame) in the directions ±y of a TCP
/// at which the object sits at `obj_in_tcp`. A finger closes on the part at that distance.
pub fn finger_reach_m(parts: &[ShapePart], obj_in_tcp: &Pose) -> (f64, f64) {
    let y_obj = obj_in_tcp.rotation.conjugate() * DVec3::Y;
    // The TCP's origin in the object frame.
    let tcp_in_obj = obj_in_tcp.inverse().translation;
    let support = |d: DVec3| -> f64 {
        parts
            .iter()
            .map(|p| {
                d.dot(p.pose.translation - tcp_in_obj)
                    + p.shape.support_m(p.pose.rotation.conjugate() * d)
            })
            .fold(f64::NEG_INFINITY, f64::max)
    };
    (support(y_obj), support(-y_obj))
}

/// What the parts of a geometry are for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PartsFor {
    /// The planner's collision checks: simple shapes that contain the part. A spur gear becomes
    /// a cylinder of its tip (addendum) radius `module · (teeth + 2) / 2` and half its face
    /// width (it contains every tooth, and a parallel gripper closes on the tips); a mesh the
    /// box bounding its vertices (a part placed at the box's centre).
    Planning,
    /// The simulator's contacts (see `docs/sim.md`): a spur gear becomes [`GEAR_SECTORS`] convex
    /// annular sectors between its bore (the inner edges tangent to the bore circle, so a shaft
    /// of the bore's radius fits) and its pitch circle (meshing gears touch at their pitch
    /// circles instead of interpenetrating with their teeth), or one cylinder of the pitch
    /// radius without a bore; a mesh becomes its convex slabs along its z
    /// ([`crate::slabs::convex_slabs`]: a screw's head and shaft), or its convex hull where it
    /// has no such slabs.
    Contact,
}

/// The parts of a journal geometry for `purpose` (boxes, cylinders, spheres and capsules are
/// kept as they are); `None` for a mesh without vertices.
pub fn parts_of_geometry(g: &Geometry, purpose: PartsFor) -> Option<Vec<ShapePart>> {
    let one = |shape| Some(vec![ShapePart::at_origin(shape)]);
    match g {
        Geometry::Box { half_extents_m } => one(Shape::Box {
            half_extents_m: DVec3::from_array(*half_extents_m),
        }),
        Geometry::Cylinder {
            radius_m,
            half_height_m,
        } => one(Shape::Cylinder {
            radius_m: *radius_m,
            half_height_m: *half_height_m,
        }),
        Geometry::Sphere { radius_m } => one(Shape::Sphere {
            radius_m: *radius_m,
        }),
        Geometry::Capsule {
            radius_m,
            half_height_m,
        } => one(Shape::Capsule {
            radius_m: *radius_m,
            half_height_m: *half_height_m,
        }),
        Geometry::SpurGear {
            module_m,
            teeth,
            face_width_m,
            bore_radius_m,
            ..
        } => match purpose {
            PartsFor::Planning => one(Shape::Cylinder {
                radius_m: module_m * (f64::from(*teeth) + 2.0) / 2.0,
                half_height_m: face_width_m / 2.0,
            }),
            PartsFor::Contact => Some(gear_contact_parts(
                0.5 * module_m * f64::from(*teeth),
                0.5 * face_width_m,
                *bore_radius_m,
            )),
        },
        Geometry::Mesh(mesh) => {
            let Aabb { lo, hi } = Aabb::from_points(&mesh.vertices);
            if mesh.vertices.is_empty() {
                return None;
            }
            let v = mesh.volume_m3().abs();
            let ext = hi - lo;
            let volume_m3 = if v > 0.0 { v } else { ext.x * ext.y * ext.z };
            match purpose {
                // The mesh's vertices about the centre of its box: the planner's collision box
                // (the part's box about its frame) is the mesh's own, and its resting faces,
                // footprint and outline are the hull's, not the box's.
                PartsFor::Planning => {
                    let centre = (hi + lo) / 2.0;
                    Some(vec![ShapePart {
                        shape: Shape::ConvexMesh {
                            vertices_m: mesh.vertices.iter().map(|&v| v - centre).collect(),
                            volume_m3,
                        },
                        pose: Pose::from_translation(centre),
                    }])
                }
                PartsFor::Contact => crate::slabs::convex_slabs(mesh).or_else(|| {
                    one(Shape::ConvexMesh {
                        vertices_m: mesh.vertices.clone(),
                        volume_m3,
                    })
                }),
            }
        }
    }
}

/// A spur gear's contact parts: pitch radius `rp`, half face width `hz`, bore radius
/// `bore_radius_m` (none if not positive); see [`PartsFor::Contact`].
fn gear_contact_parts(rp: f64, hz: f64, bore_radius_m: f64) -> Vec<ShapePart> {
    if bore_radius_m <= 0.0 {
        return vec![ShapePart::at_origin(Shape::Cylinder {
            radius_m: rp,
            half_height_m: hz,
        })];
    }
    let n = GEAR_SECTORS;
    let half = PI / n as f64;
    let r_in = (bore_radius_m + GEAR_BORE_CLEARANCE_M) / half.cos();
    (0..n)
        .map(|k| {
            let (a0, a1) = (k as f64 * TAU / n as f64, (k + 1) as f64 * TAU / n as f64);
            let ring = [(r_in, a0), (r_in, a1), (rp, a0), (rp, a1)];
            let vertices_m: Vec<DVec3> = ring
                .iter()
                .flat_map(|&(r, a)| [-hz, hz].map(|z| DVec3::new(r * a.cos(), r * a.sin(), z)))
                .collect();
            // Trapezoid (outer chord at rp, inner chord at r_in) times the width.
            let area = half.sin() * half.cos() * (rp * rp - r_in * r_in);
            ShapePart::at_origin(Shape::ConvexMesh {
                vertices_m,
                volume_m3: area * 2.0 * hz,
            })
        })
        .collect()
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn gear(bore_radius_m: f64) -> Geometry {
        Geometry::SpurGear {
            module_m: 0.002,
            teeth: 30,
            face_width_m: 0.01,
            bore_radius_m,
            pressure_angle_deg: 20.0,
        }
    }

    #[test]
    fn a_gears_planning_cylinder_contains_its_contact_parts() {
        for bore in [0.0, 0.004] {
            let planning = parts_of_geometry(&gear(bore), PartsFor::Planning).unwrap();
            let [ShapePart {
                shape:
                    Shape::Cylinder {
                        radius_m,
                        half_height_m,
                    },
                ..
            }] = planning[..]
            else {
                panic!("{planning:?}");
            };
            let contact = parts_of_geometry(&gear(bore), PartsFor::Contact).unwrap();
            assert_eq!(contact.len(), if bore > 0.0 { GEAR_SECTORS } else { 1 });
            for p in &contact {
                assert_eq!(p.pose, Pose::IDENTITY);
                match &p.shape {
                    Shape::Cylinder {
                        radius_m: r,
                        half_height_m: h,
                    } => {
                        assert!(*r < radius_m && *h <= half_height_m, "{p:?}");
                    }
                    Shape::ConvexMesh {
                        vertices_m,
                        volume_m3,
                    } => {
                        let inside = |v: &DVec3| {
                            v.truncate().length() < radius_m && v.z.abs() <= half_height_m
                        };
                        assert!(vertices_m.iter().all(inside) && *volume_m3 > 0.0, "{p:?}");
                    }
                    other => panic!("{other:?}"),
                }
            }
        }
    }

    #[test]
    fn shapes_serialise_as_the_spec_and_the_simulator_wrote_them() {
        let part = ShapePart::at_origin(Shape::Cylinder {
            radius_m: 0.5,
            half_height_m: 0.25,
        });
        let json = serde_json::to_string(&part).unwrap();
        assert!(
            json.starts_with(
                r#"{"shape":{"kind":"cylinder","radius_m":0.5,"half_height_m":0.25},"pose":"#
            ),
            "{json}"
        );
        let read: ShapePart =
            serde_json::from_str(r#"{"shape":{"kind":"box","half_extents_m":[1.0,2.0,3.0]}}"#)
                .unwrap();
        assert_eq!(
            read,
            ShapePart::at_origin(Shape::Box {
                half_extents_m: DVec3::new(1.0, 2.0, 3.0)
            })
        );
        let mesh = Shape::ConvexMesh {
            vertices_m: vec![DVec3::X],
            volume_m3: 1.0,
        };
        assert_eq!(
            serde_json::to_string(&mesh).unwrap(),
            r#"{"kind":"convex_mesh","vertices_m":[[1.0,0.0,0.0]],"volume_m3":1.0}"#
        );
    }
}
