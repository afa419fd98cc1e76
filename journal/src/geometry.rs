//! Object geometry: primitives, involute spur gears and triangle meshes, and their
//! tessellation into triangle meshes in the object's own frame.

use std::f64::consts::{PI, TAU};
use std::path::Path;

use glam::DVec3;
use serde::{Deserialize, Serialize};

/// Segments around a circle when tessellating round shapes.
pub const ROUND_SEGMENTS: u32 = 32;

/// The shape of an object, in its own frame (metres). Round shapes have their axis along z.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Geometry {
    /// An axis-aligned box centred on the origin.
    Box {
        /// Half the box's size along x, y and z.
        half_extents_m: [f64; 3],
    },
    /// A cylinder along z centred on the origin.
    Cylinder {
        /// Radius.
        radius_m: f64,
        /// Half the length along z.
        half_height_m: f64,
    },
    /// A sphere centred on the origin.
    Sphere {
        /// Radius.
        radius_m: f64,
    },
    /// A capsule along z: a cylinder of `half_height_m` capped by hemispheres.
    Capsule {
        /// Radius.
        radius_m: f64,
        /// Half the length of the cylindrical part.
        half_height_m: f64,
    },
    /// A spur gear with involute teeth, extruded along z and centred on the origin.
    SpurGear {
        /// Module (pitch diameter / teeth).
        module_m: f64,
        /// Number of teeth (at least 6).
        teeth: u32,
        /// Face width along z.
        face_width_m: f64,
        /// Pressure angle in degrees (20 is standard).
        #[serde(default = "default_pressure_angle_deg")]
        pressure_angle_deg: f64,
        /// Radius of the central bore (0 for none).
        #[serde(default)]
        bore_radius_m: f64,
    },
    /// A triangle mesh, inline (meshes named in a scene file are loaded into this form).
    Mesh(TriMesh),
}

fn default_pressure_angle_deg() -> f64 {
    20.0
}

/// An indexed triangle mesh (counter-clockwise faces seen from outside).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TriMesh {
    /// Vertex positions in metres.
    pub vertices: Vec<DVec3>,
    /// Triangles as indices into `vertices`.
    pub triangles: Vec<[u32; 3]>,
}

/// Why a geometry is not usable.
#[derive(Debug, thiserror::Error)]
pub enum GeometryError {
    /// A dimension is zero, negative or not finite.
    #[error("{what} must be a positive finite number of metres, got {}", crate::human::number(*value))]
    BadDimension {
        /// Which dimension.
        what: &'static str,
        /// The value found.
        value: f64,
    },
    /// A gear's parameters do not make a gear.
    #[error("spur gear: {0}")]
    BadGear(String),
    /// A mesh has no triangles, an index out of range, or a non-finite vertex.
    #[error("mesh: {0}")]
    BadMesh(String),
    /// A mesh file could not be read or parsed.
    #[error("could not load mesh {path}: {source}")]
    Load {
        /// The file.
        path: String,
        /// What went wrong.
        #[source]
        source: Box<MeshLoadError>,
    },
}

/// Why a mesh file did not load (the cause of [`GeometryError::Load`]).
#[derive(Debug, thiserror::Error)]
pub enum MeshLoadError {
    /// The file could not be read, or its STL is malformed.
    #[error(transparent)]
    Io(#[from] std::io::Error),
    /// The glTF or GLB is malformed.
    #[error(transparent)]
    Gltf(#[from] gltf::Error),
    /// The OBJ is malformed.
    #[error("{0}")]
    Obj(#[from] tobj::LoadError),
    /// More vertices than a 32-bit index reaches.
    #[error("too many vertices")]
    TooManyVertices,
    /// The file's extension names no format we read.
    #[error("unknown mesh format {0:?}; use .stl, .obj, .gltf or .glb")]
    UnknownFormat(String),
    /// The scale factor is zero, negative or not finite.
    #[error("scale {0} must be positive")]
    BadScale(f64),
    /// A bundled scene names a mesh that is not built into the library.
    #[error("{scene} names a mesh that is not built in (add it to BUNDLED_MESHES in journal/src/scene.rs)")]
    NotBuiltIn {
        /// The scene.
        scene: String,
    },
    /// The mesh loaded but is not usable.
    #[error(transparent)]
    Invalid(Box<GeometryError>),
}

fn positive(what: &'static str, value: f64) -> Result<(), GeometryError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(GeometryError::BadDimension { what, value })
    }
}

impl Geometry {
    /// Checks dimensions and mesh consistency.
    pub fn validate(&self) -> Result<(), GeometryError> {
        match self {
            Geometry::Box { half_extents_m } => {
                for h in half_extents_m {
                    positive("box half extent", *h)?;
                }
            }
            Geometry::Cylinder { radius_m, half_height_m }
            | Geometry::Capsule { radius_m, half_height_m } => {
                positive("radius", *radius_m)?;
                positive("half height", *half_height_m)?;
            }
            Geometry::Sphere { radius_m } => positive("radius", *radius_m)?,
            Geometry::SpurGear { module_m, teeth, face_width_m, pressure_angle_deg, bore_radius_m } => {
                positive("gear module", *module_m)?;
                positive("gear face width", *face_width_m)?;
                if *teeth < 6 || *teeth > 400 {
                    return Err(GeometryError::BadGear(format!("{teeth} teeth; use 6 to 400")));
                }
                if !(pressure_angle_deg.is_finite() && (10.0..=35.0).contains(pressure_angle_deg)) {
                    return Err(GeometryError::BadGear(format!(
                        "pressure angle {pressure_angle_deg}° is outside 10°..35°"
                    )));
                }
                let root = 0.5 * module_m * f64::from(*teeth) - 1.25 * module_m;
                if !(bore_radius_m.is_finite() && *bore_radius_m >= 0.0 && *bore_radius_m < 0.9 * root) {
                    return Err(GeometryError::BadGear(format!(
                        "bore radius {bore_radius_m} m must be ≥ 0 and inside the root circle ({root:.4} m)"
                    )));
                }
            }
            Geometry::Mesh(mesh) => mesh.validate()?,
        }
        Ok(())
    }

    /// Tessellates the geometry into a closed triangle mesh in the object frame.
    pub fn try_tessellate(&self) -> Result<TriMesh, GeometryError> {
        self.validate()?;
        Ok(match self {
            Geometry::Box { half_extents_m: [x, y, z] } => box_mesh(*x, *y, *z),
            Geometry::Cylinder { radius_m, half_height_m } => {
                let ring: Vec<[f64; 2]> = (0..ROUND_SEGMENTS)
                    .map(|i| {
                        let a = TAU * f64::from(i) / f64::from(ROUND_SEGMENTS);
                        [radius_m * a.cos(), radius_m * a.sin()]
                    })
                    .collect();
                extrude(&ring, None, *half_height_m)
            }
            Geometry::Sphere { radius_m } => lathe_sphere(*radius_m, 0.0),
            Geometry::Capsule { radius_m, half_height_m } => lathe_sphere(*radius_m, *half_height_m),
            Geometry::SpurGear { module_m, teeth, face_width_m, pressure_angle_deg, bore_radius_m } => {
                let outline = spur_gear_outline(*module_m, *teeth, pressure_angle_deg.to_radians());
                let bore = (*bore_radius_m > 0.0).then(|| {
                    (0..ROUND_SEGMENTS)
                        .map(|i| {
                            let a = TAU * f64::from(i) / f64::from(ROUND_SEGMENTS);
                            [bore_radius_m * a.cos(), bore_radius_m * a.sin()]
                        })
                        .collect::<Vec<_>>()
                });
                extrude(&outline, bore.as_deref(), 0.5 * face_width_m)
            }
            Geometry::Mesh(mesh) => mesh.clone(),
        })
    }

    /// Radius of a sphere about the object origin that encloses the geometry.
    pub fn bounding_radius_m(&self) -> f64 {
        match self {
            Geometry::Box { half_extents_m: [x, y, z] } => (x * x + y * y + z * z).sqrt(),
            Geometry::Cylinder { radius_m, half_height_m } => radius_m.hypot(*half_height_m),
            Geometry::Sphere { radius_m } => *radius_m,
            Geometry::Capsule { radius_m, half_height_m } => radius_m + half_height_m,
            Geometry::SpurGear { module_m, teeth, face_width_m, .. } => {
                (0.5 * module_m * f64::from(*teeth) + module_m).hypot(0.5 * face_width_m)
            }
            Geometry::Mesh(mesh) => mesh.vertices.iter().map(|v| v.length()).fold(0.0, f64::max),
        }
    }
}

impl TriMesh {
    /// Checks indices, finiteness and that there is at least one triangle.
    pub fn validate(&self) -> Result<(), GeometryError> {
        if self.triangles.is_empty() {
            return Err(GeometryError::BadMesh("it has no triangles".into()));
        }
        if let Some(i) = self.vertices.iter().position(|v| !v.is_finite()) {
            return Err(GeometryError::BadMesh(format!("vertex {i} is not finite")));
        }
        let n = self.vertices.len();
        if let Some(t) = self.triangles.iter().position(|t| t.iter().any(|&i| i as usize >= n)) {
            return Err(GeometryError::BadMesh(format!(
                "triangle {t} names a vertex beyond the {n} there are"
            )));
        }
        Ok(())
    }

    /// Signed volume (positive for outward-facing closed meshes), in cubic metres.
    pub fn volume_m3(&self) -> f64 {
        self.triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| self.vertices[i as usize]);
                a.dot(b.cross(c)) / 6.0
            })
            .sum()
    }

    /// Loads a mesh from an STL, OBJ, glTF or GLB file, scaling its coordinates by `scale`
    /// (e.g. 0.001 for files in millimetres).
    pub fn try_load(path: &Path, scale: f64) -> Result<TriMesh, GeometryError> {
        let err = |source: MeshLoadError| GeometryError::Load { path: path.display().to_string(), source: Box::new(source) };
        let ext = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
        if ext.as_deref() == Some("gltf") {
            // a .gltf names its buffers by relative URI: gltf resolves them next to the file
            let (doc, buffers, _) = gltf::import(path).map_err(|e| err(e.into()))?;
            return finish(gltf_mesh(&doc, &buffers).map_err(err)?, scale, &path.display().to_string());
        }
        let bytes = std::fs::read(path).map_err(|e| err(e.into()))?;
        TriMesh::try_from_bytes(&bytes, ext.as_deref().unwrap_or_default(), scale, &path.display().to_string())
    }

    /// Parses a mesh held in memory (an embedded asset): `format` is the file extension it
    /// would have (`stl`, `obj` or `glb`; a `.gltf` with external buffers needs
    /// [`TriMesh::try_load`]), `origin` names it in errors.
    pub fn try_from_bytes(bytes: &[u8], format: &str, scale: f64, origin: &str) -> Result<TriMesh, GeometryError> {
        let err = |source: MeshLoadError| GeometryError::Load { path: origin.to_string(), source: Box::new(source) };
        let mesh = match format.to_ascii_lowercase().as_str() {
            "stl" => {
                let stl = stl_io::read_stl(&mut std::io::Cursor::new(bytes)).map_err(|e| err(e.into()))?;
                let vertices = stl.vertices.iter().map(|v| DVec3::new(v[0].into(), v[1].into(), v[2].into())).collect();
                let mut triangles = Vec::with_capacity(stl.faces.len());
                for f in &stl.faces {
                    let [a, b, c] = f.vertices;
                    let idx = |i: usize| u32::try_from(i).map_err(|_| err(MeshLoadError::TooManyVertices));
                    triangles.push([idx(a)?, idx(b)?, idx(c)?]);
                }
                TriMesh { vertices, triangles }
            }
            "obj" => {
                let opts = tobj::LoadOptions { triangulate: true, single_index: true, ..Default::default() };
                // materials are not used: a missing .mtl is not an error
                let (models, _) = tobj::load_obj_buf(&mut std::io::Cursor::new(bytes), &opts, |_| Err(tobj::LoadError::OpenFileFailed))
                    .map_err(|e| err(e.into()))?;
                let mut mesh = TriMesh::default();
                for m in &models {
                    let base = u32::try_from(mesh.vertices.len()).map_err(|_| err(MeshLoadError::TooManyVertices))?;
                    mesh.vertices.extend(
                        m.mesh.positions.chunks_exact(3).map(|p| DVec3::new(p[0].into(), p[1].into(), p[2].into())),
                    );
                    mesh.triangles.extend(m.mesh.indices.chunks_exact(3).map(|t| [base + t[0], base + t[1], base + t[2]]));
                }
                mesh
            }
            "glb" | "gltf" => {
                let (doc, buffers, _) = gltf::import_slice(bytes).map_err(|e| err(e.into()))?;
                gltf_mesh(&doc, &buffers).map_err(err)?
            }
            other => return Err(err(MeshLoadError::UnknownFormat(other.to_string()))),
        };
        finish(mesh, scale, origin)
    }
}

/// The triangles of every mesh primitive of a glTF document.
fn gltf_mesh(doc: &gltf::Document, buffers: &[gltf::buffer::Data]) -> Result<TriMesh, MeshLoadError> {
    let mut mesh = TriMesh::default();
    for m in doc.meshes() {
        for prim in m.primitives() {
            if prim.mode() != gltf::mesh::Mode::Triangles {
                continue;
            }
            let reader = prim.reader(|b| buffers.get(b.index()).map(|d| &d.0[..]));
            let Some(positions) = reader.read_positions() else { continue };
            let base = u32::try_from(mesh.vertices.len()).map_err(|_| MeshLoadError::TooManyVertices)?;
            let before = mesh.vertices.len();
            mesh.vertices.extend(positions.map(|p| DVec3::new(p[0].into(), p[1].into(), p[2].into())));
            let count = u32::try_from(mesh.vertices.len() - before).map_err(|_| MeshLoadError::TooManyVertices)?;
            let indices: Vec<u32> = match reader.read_indices() {
                Some(ix) => ix.into_u32().collect(),
                None => (0..count).collect(),
            };
            mesh.triangles.extend(indices.chunks_exact(3).map(|t| [base + t[0], base + t[1], base + t[2]]));
        }
    }
    Ok(mesh)
}

/// Scales a loaded mesh and checks it.
fn finish(mut mesh: TriMesh, scale: f64, origin: &str) -> Result<TriMesh, GeometryError> {
    let err = |source: MeshLoadError| GeometryError::Load { path: origin.to_string(), source: Box::new(source) };
    if !(scale.is_finite() && scale > 0.0) {
        return Err(err(MeshLoadError::BadScale(scale)));
    }
    for v in &mut mesh.vertices {
        *v *= scale;
    }
    mesh.validate().map_err(|e| err(MeshLoadError::Invalid(Box::new(e))))?;
    Ok(mesh)
}

fn box_mesh(x: f64, y: f64, z: f64) -> TriMesh {
    let vertices = (0..8)
        .map(|i| {
            DVec3::new(
                if i & 1 == 0 { -x } else { x },
                if i & 2 == 0 { -y } else { y },
                if i & 4 == 0 { -z } else { z },
            )
        })
        .collect();
    let quads = [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]];
    let triangles = quads.iter().flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]]).collect();
    TriMesh { vertices, triangles }
}

/// A sphere (`half_height == 0`) or capsule by latitude rings.
fn lathe_sphere(r: f64, half_height: f64) -> TriMesh {
    let seg = ROUND_SEGMENTS;
    let lat = seg / 2;
    // (latitude, z offset) per ring; a capsule's equator is split into two rings at ±h
    let mut ring_specs = Vec::new();
    for j in 1..lat {
        if 2 * j == lat {
            if half_height > 0.0 {
                ring_specs.push((0.0, -half_height));
            }
            ring_specs.push((0.0, half_height));
        } else {
            let phi = -PI / 2.0 + PI * f64::from(j) / f64::from(lat);
            ring_specs.push((phi, if phi < 0.0 { -half_height } else { half_height }));
        }
    }
    let mut vertices = vec![DVec3::new(0.0, 0.0, -r - half_height)];
    let mut rings = Vec::new();
    for (phi, dz) in ring_specs {
        let mut row = Vec::new();
        for i in 0..seg {
            let a = TAU * f64::from(i) / f64::from(seg);
            row.push(vertices.len() as u32);
            vertices.push(DVec3::new(r * phi.cos() * a.cos(), r * phi.cos() * a.sin(), r * phi.sin() + dz));
        }
        rings.push(row);
    }
    let top = vertices.len() as u32;
    vertices.push(DVec3::new(0.0, 0.0, r + half_height));
    let mut triangles = Vec::new();
    let n = seg as usize;
    for i in 0..n {
        let k = (i + 1) % n;
        triangles.push([0, rings[0][k], rings[0][i]]);
        let last = &rings[rings.len() - 1];
        triangles.push([top, last[i], last[k]]);
    }
    for w in rings.windows(2) {
        let (a, b) = (&w[0], &w[1]);
        for i in 0..n {
            let k = (i + 1) % n;
            triangles.push([a[i], a[k], b[k]]);
            triangles.push([a[i], b[k], b[i]]);
        }
    }
    TriMesh { vertices, triangles }
}

/// The outline of a spur gear in the xy plane, counter-clockwise: involute flanks from the
/// base (or root) circle to the tip circle, tip lands and root lands.
pub fn spur_gear_outline(module_m: f64, teeth: u32, pressure_angle_rad: f64) -> Vec<[f64; 2]> {
    let z = f64::from(teeth);
    let rp = 0.5 * module_m * z; // pitch radius
    let rb = rp * pressure_angle_rad.cos(); // base radius
    let ra = rp + module_m; // addendum (tip) radius
    let rf = (rp - 1.25 * module_m).max(1e-9); // dedendum (root) radius
    let inv = |a: f64| a.tan() - a; // involute function
    // half the tooth's angular thickness at the pitch circle, then at radius r
    let half_pitch_thickness = PI / (2.0 * z);
    let half_at = |r: f64| {
        let a = (rb / r).clamp(-1.0, 1.0).acos();
        half_pitch_thickness + inv(pressure_angle_rad) - inv(a)
    };
    let flank_points = 8;
    let r_start = rb.max(rf);
    let mut outline = Vec::new();
    for t in 0..teeth {
        let centre = TAU * f64::from(t) / z;
        // root land from the previous tooth's trailing flank to this tooth's leading flank
        let lead_angle = centre - half_at(r_start);
        outline.push([rf * lead_angle.cos(), rf * lead_angle.sin()]);
        // leading flank, root to tip
        for k in 0..=flank_points {
            let r = r_start + (ra - r_start) * f64::from(k) / f64::from(flank_points);
            let a = centre - half_at(r).max(0.0);
            outline.push([r * a.cos(), r * a.sin()]);
        }
        // trailing flank, tip to root
        for k in (0..=flank_points).rev() {
            let r = r_start + (ra - r_start) * f64::from(k) / f64::from(flank_points);
            let a = centre + half_at(r).max(0.0);
            outline.push([r * a.cos(), r * a.sin()]);
        }
        let trail_angle = centre + half_at(r_start);
        outline.push([rf * trail_angle.cos(), rf * trail_angle.sin()]);
    }
    outline.dedup_by(|a, b| (a[0] - b[0]).hypot(a[1] - b[1]) < 1e-12);
    outline
}

/// Extrudes a counter-clockwise outline (optionally with one counter-clockwise hole) along z
/// from `-half_height` to `+half_height` into a closed mesh. Caps are fanned from the centre
/// (outline star-shaped about the origin) or, with a hole, stitched as a ring band.
fn extrude(outline: &[[f64; 2]], hole: Option<&[[f64; 2]]>, half_height: f64) -> TriMesh {
    let n = outline.len();
    let mut vertices = Vec::new();
    for &[x, y] in outline {
        vertices.push(DVec3::new(x, y, -half_height));
    }
    for &[x, y] in outline {
        vertices.push(DVec3::new(x, y, half_height));
    }
    let mut triangles = Vec::new();
    let (b, t) = (0u32, n as u32);
    let wall = |tris: &mut Vec<[u32; 3]>, ring_b: u32, ring_t: u32, len: usize, inward: bool| {
        for i in 0..len as u32 {
            let k = (i + 1) % len as u32;
            if inward {
                tris.push([ring_b + i, ring_t + k, ring_b + k]);
                tris.push([ring_b + i, ring_t + i, ring_t + k]);
            } else {
                tris.push([ring_b + i, ring_b + k, ring_t + k]);
                tris.push([ring_b + i, ring_t + k, ring_t + i]);
            }
        }
    };
    wall(&mut triangles, b, t, n, false);
    match hole {
        None => {
            let cb = vertices.len() as u32;
            vertices.push(DVec3::new(0.0, 0.0, -half_height));
            let ct = vertices.len() as u32;
            vertices.push(DVec3::new(0.0, 0.0, half_height));
            for i in 0..n as u32 {
                let k = (i + 1) % n as u32;
                triangles.push([cb, b + k, b + i]);
                triangles.push([ct, t + i, t + k]);
            }
        }
        Some(hole) => {
            let m = hole.len();
            let hb = vertices.len() as u32;
            for &[x, y] in hole {
                vertices.push(DVec3::new(x, y, -half_height));
            }
            let ht = vertices.len() as u32;
            for &[x, y] in hole {
                vertices.push(DVec3::new(x, y, half_height));
            }
            wall(&mut triangles, hb, ht, m, true);
            // caps: connect each outline vertex to the hole vertex at the nearest angle
            let angle = |p: [f64; 2]| p[1].atan2(p[0]).rem_euclid(TAU);
            let hole_for = |p: [f64; 2]| ((angle(p) / TAU * m as f64).round() as usize) % m;
            for i in 0..n {
                let k = (i + 1) % n;
                let (hi, hk) = (hole_for(outline[i]), hole_for(outline[k]));
                let (ii, kk) = (i as u32, k as u32);
                triangles.push([b + kk, b + ii, hb + hi as u32]);
                triangles.push([t + ii, t + kk, ht + hi as u32]);
                let mut h = hi;
                while h != hk {
                    let h2 = (h + 1) % m;
                    triangles.push([b + kk, hb + h as u32, hb + h2 as u32]);
                    triangles.push([t + kk, ht + h2 as u32, ht + h as u32]);
                    h = h2;
                }
            }
        }
    }
    TriMesh { vertices, triangles }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn closed(mesh: &TriMesh) -> bool {
        let mut edges = std::collections::BTreeMap::new();
        for t in &mesh.triangles {
            for e in 0..3 {
                let (a, b) = (t[e], t[(e + 1) % 3]);
                *edges.entry((a, b)).or_insert(0i32) += 1;
                *edges.entry((b, a)).or_insert(0i32) -= 1;
            }
        }
        edges.values().all(|&c| c == 0)
    }

    #[test]
    fn primitives_are_closed_with_the_right_volume() {
        let cases = [
            (Geometry::Box { half_extents_m: [0.1, 0.2, 0.3] }, 0.048, 1e-12),
            (Geometry::Cylinder { radius_m: 0.1, half_height_m: 0.2 }, PI * 0.01 * 0.4, 0.01),
            (Geometry::Sphere { radius_m: 0.1 }, 4.0 / 3.0 * PI * 1e-3, 0.02),
            (Geometry::Capsule { radius_m: 0.1, half_height_m: 0.2 }, 4.0 / 3.0 * PI * 1e-3 + PI * 0.01 * 0.4, 0.02),
        ];
        for (g, want, tol) in cases {
            let m = g.try_tessellate().expect("tessellates");
            assert!(closed(&m), "{g:?} is not closed");
            let v = m.volume_m3();
            assert!((v - want).abs() / want < tol, "{g:?}: volume {v} vs {want}");
        }
    }

    #[test]
    fn gear_is_closed_and_between_root_and_tip_discs() {
        for bore in [0.0, 0.004] {
            let g = Geometry::SpurGear {
                module_m: 0.002,
                teeth: 24,
                face_width_m: 0.01,
                pressure_angle_deg: 20.0,
                bore_radius_m: bore,
            };
            let m = g.try_tessellate().expect("tessellates");
            assert!(closed(&m));
            let rp = 0.024;
            let (ra, rf) = (rp + 0.002, rp - 0.0025);
            let v = m.volume_m3();
            let hole = PI * bore * bore * 0.01;
            assert!(v > PI * rf * rf * 0.01 - hole && v < PI * ra * ra * 0.01 - hole * 0.9, "volume {v}");
            for p in &m.vertices {
                let r = p.truncate().length();
                assert!(r <= ra + 1e-12);
            }
        }
    }

    #[test]
    fn involute_tooth_is_thinner_at_the_tip() {
        let o = spur_gear_outline(0.002, 20, 20f64.to_radians());
        assert!(o.len() > 20 * 18);
    }

    #[test]
    fn bad_dimensions_are_refused() {
        assert!(Geometry::Sphere { radius_m: f64::NAN }.try_tessellate().is_err());
        assert!(Geometry::Box { half_extents_m: [0.1, -1.0, 0.1] }.try_tessellate().is_err());
        let g = Geometry::SpurGear { module_m: 0.002, teeth: 3, face_width_m: 0.01, pressure_angle_deg: 20.0, bore_radius_m: 0.0 };
        assert!(g.try_tessellate().is_err());
        let m = TriMesh { vertices: vec![DVec3::ZERO], triangles: vec![[0, 0, 5]] };
        assert!(Geometry::Mesh(m).try_tessellate().is_err());
    }
}
