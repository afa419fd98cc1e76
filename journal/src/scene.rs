//! Scenes: the objects on the table (geometry, mass, friction, start and authored poses), the
//! table and obstacles, read from TOML files. The scenes of `assets/scenes/` and the meshes they
//! name are built into the library ([`load_bundled_scene`]), so a binary works wherever it is
//! copied or installed.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use glam::{DQuat, DVec3, EulerRot};
use serde::{Deserialize, Serialize};

use crate::geometry::{Geometry, GeometryError, MeshLoadError, TriMesh};
use crate::pose::Pose;

/// Default padding (metres) between a member's geometry and its group's hull.
pub const DEFAULT_HULL_PADDING_M: f64 = 0.01;

/// How far from the table top a person's head and hands can be in a session (metres): a
/// scripted position farther away is refused.
pub const TABLE_REACH_M: f64 = 2.0;

/// A resolved scene: everything needed to build the initial state, with mesh files loaded.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Scene {
    /// Short name, e.g. `gear-train`.
    pub name: String,
    /// A sentence for people.
    #[serde(default)]
    pub description: String,
    /// The work surface.
    pub table: Table,
    /// Static boxes the robot must avoid.
    #[serde(default)]
    pub obstacles: Vec<Obstacle>,
    /// The parts, in a fixed order (the order of the file).
    pub objects: Vec<SceneObject>,
    /// Hull padding per nesting level.
    pub hull_padding_m: f64,
}

/// The table: its top is the plane z = 0, a rectangle in x and y (metres).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Table {
    /// Centre of the table top in x and y.
    pub center_m: [f64; 2],
    /// Size of the table top in x and y.
    pub size_m: [f64; 2],
}

impl Table {
    /// The distance from `p` to the table top (the rectangle at z = 0), in metres.
    pub fn distance_m(&self, p: DVec3) -> f64 {
        let [cx, cy] = self.center_m;
        let [w, h] = self.size_m;
        let d = DVec3::new(((p.x - cx).abs() - w / 2.0).max(0.0), ((p.y - cy).abs() - h / 2.0).max(0.0), p.z.abs());
        // scaled, so that 1e308 is 1e308 m away, not infinitely far
        let m = d.max_element();
        if m > 0.0 && m.is_finite() {
            m * (d / m).length()
        } else {
            m
        }
    }

    /// Refuses a position beyond [`TABLE_REACH_M`] of the table top, saying how far it is.
    pub fn check_reach(&self, what: &str, p: DVec3) -> Result<(), String> {
        let d = self.distance_m(p);
        if d.is_finite() && d <= TABLE_REACH_M {
            return Ok(());
        }
        Err(format!(
            "{what} {} m is {} m from the table; a session's head and hands stay within {} m of it",
            crate::human::vec3(p),
            crate::human::number(d),
            TABLE_REACH_M
        ))
    }
}

/// A static box obstacle.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Obstacle {
    /// Its name.
    pub name: String,
    /// Half extents along its own axes.
    pub half_extents_m: [f64; 3],
    /// Its pose in the world.
    pub pose: Pose,
}

/// One part: a virtual replica of a physical object.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SceneObject {
    /// Unique name, e.g. `gear_a`.
    pub name: String,
    /// Shape in the object's frame.
    pub geometry: Geometry,
    /// Mass in kilograms.
    pub mass_kg: f64,
    /// Coulomb friction coefficient.
    pub friction: f64,
    /// Where the physical part lies on the table.
    pub start_pose: Pose,
    /// Where the replica is first shown in XR (the authored pose before any edit).
    pub authored_pose: Pose,
}

/// Why a scene file could not be used.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    /// The file could not be read.
    #[error("could not read scene {path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// The TOML does not parse or does not match the scene format.
    #[error("scene {path} is not a valid scene file: {source}")]
    Parse {
        /// The file.
        path: String,
        /// What the parser said.
        #[source]
        source: Box<SceneSyntaxError>,
    },
    /// An object's geometry is unusable.
    #[error("object {object}: {source}")]
    Geometry {
        /// The object.
        object: String,
        /// The cause.
        source: GeometryError,
    },
    /// No bundled scene has this name.
    #[error("there is no bundled scene {name:?} (bundled: {}); give the path of a .toml scene file for another", BUNDLED_SCENES.map(|(n, _)| n).join(", "))]
    Unknown {
        /// The name asked for.
        name: String,
    },
    /// Any other inconsistency.
    #[error("scene {scene}: {reason}")]
    Invalid {
        /// The scene.
        scene: String,
        /// What is wrong.
        reason: String,
    },
}

/// What does not parse in a scene (the cause of [`SceneError::Parse`]).
#[derive(Debug, thiserror::Error)]
pub enum SceneSyntaxError {
    /// The TOML does not parse or does not match the scene format.
    #[error("{0}")]
    Toml(#[source] toml::de::Error),
    /// An object's geometry table does not match its kind.
    #[error("object {object}: geometry: {source}")]
    Geometry {
        /// The object.
        object: String,
        /// What the parser said.
        #[source]
        source: toml::de::Error,
    },
    /// A journal's scene record is not the canonical JSON.
    #[error("{0}")]
    Json(#[source] serde_json::Error),
}

/// A pose as people write it in a scene file.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct PoseFile {
    position_m: [f64; 3],
    /// Roll, pitch, yaw in degrees (rotations about x, then y, then z, extrinsic).
    #[serde(default)]
    rpy_deg: Option<[f64; 3]>,
    /// A quaternion `[x, y, z, w]`, instead of `rpy_deg`.
    #[serde(default)]
    quat_xyzw: Option<[f64; 4]>,
}

impl PoseFile {
    fn resolve(&self) -> Result<Pose, String> {
        let rotation = match (self.rpy_deg, self.quat_xyzw) {
            (Some(_), Some(_)) => return Err("give rpy_deg or quat_xyzw, not both".into()),
            (Some([r, p, y]), None) => {
                DQuat::from_euler(EulerRot::ZYX, y.to_radians(), p.to_radians(), r.to_radians())
            }
            (None, Some([x, y, z, w])) => DQuat::from_xyzw(x, y, z, w),
            (None, None) => DQuat::IDENTITY,
        };
        Pose::new(DVec3::from_array(self.position_m), rotation)
            .try_normalized()
            .map_err(|e| e.to_string())
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SceneFile {
    name: String,
    #[serde(default)]
    description: String,
    #[serde(default)]
    hull_padding_m: Option<f64>,
    table: Table,
    #[serde(default)]
    obstacles: Vec<ObstacleFile>,
    objects: Vec<ObjectFile>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ObstacleFile {
    name: String,
    half_extents_m: [f64; 3],
    pose: PoseFile,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ObjectFile {
    name: String,
    geometry: toml::Value,
    mass_kg: f64,
    #[serde(default = "default_friction")]
    friction: f64,
    start: PoseFile,
    #[serde(default)]
    authored: Option<PoseFile>,
}

fn default_friction() -> f64 {
    0.8
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct MeshFile {
    #[allow(dead_code)]
    kind: String,
    path: PathBuf,
    #[serde(default = "one")]
    scale: f64,
}

fn one() -> f64 {
    1.0
}

/// An object of a scene whose geometry does not tessellate.
#[derive(Debug, thiserror::Error)]
#[error("object {object:?}: its geometry does not tessellate: {source}")]
pub struct TessellateError {
    /// The object.
    pub object: String,
    /// Why.
    #[source]
    pub source: GeometryError,
}

impl Scene {
    /// Every object's closed triangle mesh in its object frame, in scene order (what the hull
    /// process, xr's selection and the viewers draw and hull).
    pub fn try_tessellate_objects(&self) -> Result<Vec<TriMesh>, TessellateError> {
        self.objects
            .iter()
            .map(|o| o.geometry.try_tessellate().map_err(|source| TessellateError { object: o.name.clone(), source }))
            .collect()
    }

    /// Reads and validates a scene file; mesh paths are relative to the file's folder.
    pub fn try_load(path: &Path) -> Result<Scene, SceneError> {
        let text = std::fs::read_to_string(path)
            .map_err(|source| SceneError::Io { path: path.display().to_string(), source })?;
        let dir = path.parent().unwrap_or(Path::new("."));
        Scene::try_from_toml(&text, dir, &path.display().to_string())
    }

    /// Parses a scene from TOML text; `base_dir` resolves mesh paths, `origin` names the text in errors.
    pub fn try_from_toml(text: &str, base_dir: &Path, origin: &str) -> Result<Scene, SceneError> {
        Scene::parse(text, origin, &|path, scale| TriMesh::try_load(&base_dir.join(path), scale))
    }

    /// Parses a scene; `mesh` loads a `mesh_file` geometry (its path as written, its scale).
    fn parse(text: &str, origin: &str, mesh: &dyn Fn(&Path, f64) -> Result<TriMesh, GeometryError>) -> Result<Scene, SceneError> {
        let parse = |source: SceneSyntaxError| SceneError::Parse { path: origin.to_string(), source: Box::new(source) };
        let file: SceneFile = toml::from_str(text).map_err(|e| parse(SceneSyntaxError::Toml(e)))?;
        let invalid = |reason: String| SceneError::Invalid { scene: file.name.clone(), reason };
        let mut objects = Vec::with_capacity(file.objects.len());
        for o in &file.objects {
            let kind = o.geometry.get("kind").and_then(|k| k.as_str()).unwrap_or_default();
            let geometry = if kind == "mesh_file" {
                let m: MeshFile = o.geometry.clone().try_into().map_err(|source: toml::de::Error| {
                    parse(SceneSyntaxError::Geometry { object: o.name.clone(), source })
                })?;
                let mesh = mesh(&m.path, m.scale)
                    .map_err(|source| SceneError::Geometry { object: o.name.clone(), source })?;
                Geometry::Mesh(mesh)
            } else {
                o.geometry.clone().try_into().map_err(|source: toml::de::Error| {
                    parse(SceneSyntaxError::Geometry { object: o.name.clone(), source })
                })?
            };
            let start_pose =
                o.start.resolve().map_err(|e| invalid(format!("object {}: start pose: {e}", o.name)))?;
            let authored_pose = match &o.authored {
                Some(p) => p.resolve().map_err(|e| invalid(format!("object {}: authored pose: {e}", o.name)))?,
                None => start_pose,
            };
            objects.push(SceneObject {
                name: o.name.clone(),
                geometry,
                mass_kg: o.mass_kg,
                friction: o.friction,
                start_pose,
                authored_pose,
            });
        }
        let mut obstacles = Vec::new();
        for ob in &file.obstacles {
            let pose = ob.pose.resolve().map_err(|e| invalid(format!("obstacle {}: {e}", ob.name)))?;
            obstacles.push(Obstacle { name: ob.name.clone(), half_extents_m: ob.half_extents_m, pose });
        }
        let scene = Scene {
            name: file.name.clone(),
            description: file.description.clone(),
            table: file.table.clone(),
            obstacles,
            objects,
            hull_padding_m: file.hull_padding_m.unwrap_or(DEFAULT_HULL_PADDING_M),
        };
        scene.validate()?;
        Ok(scene)
    }

    /// Checks names, masses, poses and geometry.
    pub fn validate(&self) -> Result<(), SceneError> {
        let invalid = |reason: String| SceneError::Invalid { scene: self.name.clone(), reason };
        if self.objects.is_empty() {
            return Err(invalid("it has no objects".into()));
        }
        let [w, h] = self.table.size_m;
        if !(w.is_finite() && h.is_finite() && w > 0.0 && h > 0.0 && self.table.center_m.iter().all(|c| c.is_finite())) {
            return Err(invalid("table size must be positive and finite".into()));
        }
        let mut names = BTreeSet::new();
        for o in &self.objects {
            if o.name.is_empty()
                || !o.name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
            {
                return Err(invalid(format!(
                    "object name {:?} must be non-empty letters, digits, '_' or '-'",
                    o.name
                )));
            }
            if !names.insert(o.name.as_str()) {
                return Err(invalid(format!("two objects are named {}", o.name)));
            }
            if !(o.mass_kg.is_finite() && o.mass_kg > 0.0) {
                return Err(invalid(format!("object {}: mass {} kg must be positive", o.name, crate::human::number(o.mass_kg))));
            }
            if !(o.friction.is_finite() && o.friction >= 0.0) {
                return Err(invalid(format!("object {}: friction {} must be ≥ 0", o.name, crate::human::number(o.friction))));
            }
            for (what, p) in [("start", &o.start_pose), ("authored", &o.authored_pose)] {
                p.try_normalized().map_err(|e| invalid(format!("object {}: {what} pose: {e}", o.name)))?;
                self.table.check_reach(&format!("object {}: {what} position", o.name), p.translation).map_err(&invalid)?;
            }
            o.geometry
                .validate()
                .map_err(|source| SceneError::Geometry { object: o.name.clone(), source })?;
        }
        if !(self.hull_padding_m.is_finite() && self.hull_padding_m >= 0.0) {
            return Err(invalid(format!("hull_padding_m {} must be ≥ 0", crate::human::number(self.hull_padding_m))));
        }
        for ob in &self.obstacles {
            if !ob.half_extents_m.iter().all(|h| h.is_finite() && *h > 0.0) {
                return Err(invalid(format!("obstacle {}: half extents must be positive", ob.name)));
            }
        }
        Ok(())
    }

    /// The index of the object with this name.
    pub fn object_index(&self, name: &str) -> Option<usize> {
        self.objects.iter().position(|o| o.name == name)
    }

    /// The canonical JSON of the resolved scene (stored in journals).
    pub fn to_canonical_json(&self) -> Result<String, serde_json::Error> {
        serde_json::to_string(self)
    }

    /// Parses a scene from its canonical JSON and validates it.
    pub fn try_from_json(json: &str) -> Result<Scene, SceneError> {
        let scene: Scene = serde_json::from_str(json)
            .map_err(|e| SceneError::Parse { path: "journal scene record".into(), source: Box::new(SceneSyntaxError::Json(e)) })?;
        scene.validate()?;
        Ok(scene)
    }

    /// A hash of the canonical JSON (hex BLAKE3): the same scene gives the same hash everywhere.
    pub fn hash_hex(&self) -> Result<String, serde_json::Error> {
        Ok(blake3::hash(self.to_canonical_json()?.as_bytes()).to_hex().to_string())
    }
}

/// The bundled scenes (`assets/scenes/NAME.toml`), built in.
const BUNDLED_SCENES: [(&str, &str); 3] = [
    ("gear-train", include_str!("../../assets/scenes/gear-train.toml")),
    ("plates-and-screw", include_str!("../../assets/scenes/plates-and-screw.toml")),
    ("fixture", include_str!("../../assets/scenes/fixture.toml")),
];

/// The mesh files the bundled scenes name, by the path they are written with (relative to
/// `assets/scenes/`), built in.
const BUNDLED_MESHES: [(&str, &[u8]); 1] = [("../meshes/screw.obj", include_bytes!("../../assets/meshes/screw.obj"))];

/// The names of the bundled scenes.
pub fn bundled_scene_names() -> impl Iterator<Item = &'static str> {
    BUNDLED_SCENES.iter().map(|(name, _)| *name)
}

/// Loads a bundled scene by name (see [`bundled_scene_names`]): from the copy built into the
/// library, with its meshes, whatever the working folder and wherever the source tree is.
pub fn load_bundled_scene(name: &str) -> Result<Scene, SceneError> {
    let (_, text) = BUNDLED_SCENES.iter().find(|(n, _)| *n == name).ok_or_else(|| SceneError::Unknown { name: name.to_string() })?;
    let origin = format!("bundled scene {name}");
    Scene::parse(text, &origin, &|path, scale| {
        let written = path.to_string_lossy();
        let (_, bytes) = BUNDLED_MESHES.iter().find(|(p, _)| *p == written).ok_or_else(|| GeometryError::Load {
            path: written.to_string(),
            source: Box::new(MeshLoadError::NotBuiltIn { scene: origin.clone() }),
        })?;
        let format = path.extension().and_then(|e| e.to_str()).unwrap_or_default();
        TriMesh::try_from_bytes(bytes, format, scale, &format!("{written} (built in)"))
    })
}
