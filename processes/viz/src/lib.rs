//! Tandem's Rerun visualisation as a pure logging core: journal states, hull sets, controller
//! frames, plans and simulator states go in, Rerun archetypes come out on a
//! [`re_sdk::RecordingStream`] (in memory, saved to an `.rrd`, or connected to a viewer).
//!
//! # Use
//! ```no_run
//! # fn main() -> Result<(), tandem_viz::VizError> {
//! # let scene = tandem_journal::scene::load_bundled_scene("gear-train").map_err(|e| tandem_viz::VizError::Input(e.to_string()))?;
//! # let state = tandem_journal::State::new(&scene);
//! let rec = tandem_viz::recording_to_file("tandem", std::path::Path::new("out.rrd"))?;
//! let mut viz = tandem_viz::VizLogger::try_new(rec, &scene)?; // static scene, robot, blueprint
//! let padding = tandem_hull::scene_padding(&scene, &Default::default());
//! let mut hulls = tandem_viz::SceneHulls::try_new(&scene, padding)?;
//! let set = hulls.try_update(&state)?;
//! viz.log_state(state.seq, 0, &state, &set)?; // timeline `seq` (and `session_time`)
//! viz.flush()?;
//! # Ok(()) }
//! ```
//! - [`VizLogger::log_state`]: the hierarchy after event `seq` with its hulls. Objects are
//!   entities under their group's path (`world/groups/<id>/<child id>/<object>`), hulls sit at
//!   `…/hull` in the paper's two styles (relative: translucent orange mesh; absolute: blue
//!   wireframe line strips). A hull the visibility rule hides is logged at
//!   `world/hidden/groups/…/hull` (kept, not dropped; the default 3D view leaves it out), and
//!   an object lying inside a hull it does not belong to gets a red `…/flag` marker.
//! - [`VizLogger::log_event`]: one journal event as a TextLog at `events`.
//! - [`VizLogger::log_frame`]: controller poses and rays, what each hand holds or points at,
//!   feedback messages, and the visibility of nested hulls (from the grammar's
//!   [`tandem_xr::FrameOutput`]).
//! - [`VizLogger::log_rejection`]: a refused command (TextLog, WARN, at `events/rejections`).
//! - [`VizLogger::log_plan`] / [`VizLogger::log_plan_failure`]: the plan (order labels and
//!   arrows, end-effector paths as line strips) or why there is none.
//! - [`VizLogger::log_sim_state`]: the UR5's joints (link transforms of its capsule meshes)
//!   and object poses from the simulator on the `sim_time` timeline.
//!
//! Timelines: `seq` (journal events; states, events, frames and the plan), `session_time`
//! (the session clock of events and frames) and `sim_time` (simulated seconds). Rerun's own
//! `log_time`/`log_tick` are off, so the same input gives the same data. The blueprint
//! ([`send_blueprint`], sent by [`VizLogger::try_new`]) opens on a 3D view of the world beside
//! the event log.
//! The entity tree is listed in [`paths`].

mod blueprint;
pub mod hulls;
mod live;
pub mod paths;
mod replay;
mod style;

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

use glam::{DAffine3, DQuat, DVec3};
use re_sdk::RecordingStream;
use tandem_hull::{Hull, HullDigest, HullSet};
use tandem_journal::{EditEvent, GroupId, Mode, Scene, State};
use tandem_robot::plan::{Plan, SegmentKind};
use tandem_robot::{Joints, Kinematics, RobotModel};
use tandem_xr::grammar::HeldView;
use tandem_xr::{ControllerFrame, FrameOutput, Hand};

pub use blueprint::{send_blueprint, Camera};
pub use hulls::{intruders, Intruder, SceneHulls};
pub use live::{AckIn, FrameIn, GroupHullIn, LiveCounters, LiveViz};
pub use replay::{replay_journal, PlanOutcome, Planner, ReplayOptions, ReplayReport};

/// Timeline of journal events.
pub const TIMELINE_SEQ: &str = "seq";
/// Timeline of the session clock (event and frame times), in seconds.
pub const TIMELINE_SESSION: &str = "session_time";
/// Timeline of simulated time, in seconds.
pub const TIMELINE_SIM: &str = "sim_time";

/// Cartesian samples per joint-space edge of a plan path (joint motion curves in space).
pub const PATH_SAMPLES_PER_EDGE: usize = 8;

/// What can go wrong while logging.
#[derive(Debug, thiserror::Error)]
pub enum VizError {
    /// Rerun refused a log call or could not open its sink.
    #[error("rerun: {0}")]
    Rerun(#[from] re_sdk::RecordingStreamError),
    /// The recording could not be flushed to its sink.
    #[error("rerun: flushing the recording failed: {0}")]
    Flush(String),
    /// An object's geometry could not be tessellated.
    #[error("the scene cannot be drawn: {0}")]
    Geometry(#[from] tandem_journal::TessellateError),
    /// The hull library rejected the hierarchy.
    #[error("hulls: {0}")]
    Hull(#[from] tandem_hull::HullError),
    /// The hulls of a state could not be computed (a state of another scene, a bad group).
    #[error("hulls: {0}")]
    StateHulls(#[from] tandem_hull::process::HullProcessError),
    /// The scene's selection geometry (the grammar's replay) could not be prepared.
    #[error("the scene's selection geometry: {0}")]
    SceneGeometry(#[from] tandem_xr::geometry::GeometryPrepError),
    /// The robot description could not be loaded.
    #[error("robot: {0}")]
    Robot(#[from] tandem_robot::RobotError),
    /// The input does not fit (a state of another scene, an unknown object).
    #[error("{0}")]
    Input(String),
}

/// A recording stream that writes an `.rrd` file (log time and tick off).
pub fn recording_to_file(application_id: &'static str, path: &Path) -> Result<RecordingStream, VizError> {
    let rec = re_sdk::RecordingStreamBuilder::new(application_id).save(path)?;
    configure(&rec);
    Ok(rec)
}

/// A recording stream kept in memory (for tests and benchmarks), with its storage.
pub fn recording_in_memory(application_id: &'static str) -> Result<(RecordingStream, re_sdk::sink::MemorySinkStorage), VizError> {
    let (rec, storage) = re_sdk::RecordingStreamBuilder::new(application_id).memory()?;
    configure(&rec);
    Ok((rec, storage))
}

/// A recording stream connected to a running viewer at `url` (e.g.
/// `rerun+http://127.0.0.1:9876/proxy`), or the default local viewer when `None`.
pub fn recording_connected(application_id: &'static str, url: Option<&str>) -> Result<RecordingStream, VizError> {
    let builder = re_sdk::RecordingStreamBuilder::new(application_id);
    let rec = match url {
        Some(u) => builder.connect_grpc_opts(u.to_string())?,
        None => builder.connect_grpc()?,
    };
    configure(&rec);
    Ok(rec)
}

fn configure(rec: &RecordingStream) {
    rec.set_log_time_enabled(false);
    rec.set_log_tick_enabled(false);
}

fn v3(p: DVec3) -> [f32; 3] {
    [p.x as f32, p.y as f32, p.z as f32]
}

fn quat(q: DQuat) -> re_sdk_types::datatypes::Quaternion {
    let q = q.normalize();
    re_sdk_types::datatypes::Quaternion::from_xyzw([q.x as f32, q.y as f32, q.z as f32, q.w as f32])
}

fn transform(translation: DVec3, rotation: DQuat) -> re_sdk_types::archetypes::Transform3D {
    re_sdk_types::archetypes::Transform3D::from_translation_rotation(v3(translation), quat(rotation))
}

fn affine_transform(a: &DAffine3) -> re_sdk_types::archetypes::Transform3D {
    transform(a.translation, DQuat::from_mat3(&a.matrix3))
}

/// A flat-shaded triangle mesh: one vertex per triangle corner with its face normal.
fn flat_mesh(vertices: &[DVec3], triangles: &[[u32; 3]], color: [u8; 4]) -> re_sdk_types::archetypes::Mesh3D {
    let mut positions = Vec::with_capacity(triangles.len() * 3);
    let mut normals = Vec::with_capacity(triangles.len() * 3);
    for t in triangles {
        let (Some(&a), Some(&b), Some(&c)) =
            (vertices.get(t[0] as usize), vertices.get(t[1] as usize), vertices.get(t[2] as usize))
        else {
            continue;
        };
        let n = (b - a).cross(c - a).normalize_or_zero();
        for p in [a, b, c] {
            positions.push(v3(p));
            normals.push(v3(n));
        }
    }
    re_sdk_types::archetypes::Mesh3D::new(positions).with_vertex_normals(normals).with_albedo_factor(re_sdk_types::datatypes::Rgba32::from(color))
}

/// The edges of a hull as line strips, without the diagonals of coplanar triangle pairs.
fn hull_edges(hull: &Hull) -> Vec<Vec<[f32; 3]>> {
    let mut faces_of_edge: BTreeMap<(u32, u32), Vec<usize>> = BTreeMap::new();
    for (f, t) in hull.faces.iter().enumerate() {
        for (a, b) in [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])] {
            faces_of_edge.entry((a.min(b), a.max(b))).or_default().push(f);
        }
    }
    let mut strips = Vec::new();
    for ((a, b), faces) in faces_of_edge {
        let coplanar = match faces.as_slice() {
            [f, g] => match (hull.planes.get(*f), hull.planes.get(*g)) {
                (Some(p), Some(q)) => p.normal.dot(q.normal) > 1.0 - 1e-9,
                _ => false,
            },
            _ => false,
        };
        if coplanar {
            continue;
        }
        if let (Some(&pa), Some(&pb)) = (hull.vertices.get(a as usize), hull.vertices.get(b as usize)) {
            strips.push(vec![v3(pa), v3(pb)]);
        }
    }
    strips
}

/// What is logged at an object's entity.
#[derive(Clone, Debug, PartialEq)]
struct ObjectItem {
    index: usize,
    pose: [u64; 7],
    flagged: bool,
}

/// What is logged at a hull's entity.
#[derive(Clone, Debug, PartialEq)]
struct HullItem {
    fingerprint: [u8; 32],
    mode: Mode,
}

#[derive(Clone, Debug, PartialEq)]
enum Item {
    Object(ObjectItem),
    Hull(HullItem),
    Flag(String),
}

fn pose_bits(t: DVec3, r: DQuat) -> [u64; 7] {
    [t.x, t.y, t.z, r.x, r.y, r.z, r.w].map(f64::to_bits)
}

/// The last hierarchy state and hulls logged, for re-deriving hull visibility per frame.
#[derive(Debug, Clone)]
struct Current {
    seq: u64,
    time_ns: u64,
    state: State,
    hulls: HullSet,
}

/// Logs Tandem's data to a Rerun recording. See the crate docs for what goes where.
#[derive(Debug)]
pub struct VizLogger {
    rec: RecordingStream,
    scene: Scene,
    meshes: Vec<tandem_journal::TriMesh>,
    kinematics: Kinematics,
    robot: RobotModel,
    logged: BTreeMap<String, Item>,
    current: Option<Current>,
    /// Nested hulls the grammar shows (from the last frame).
    frame_visible: BTreeSet<GroupId>,
    /// Feedback messages already logged (hand, message, until_ns).
    feedback_seen: BTreeSet<(usize, String, u64)>,
    sim_objects_logged: BTreeSet<String>,
    /// The digest of the hulls logged for each state seq.
    hull_digests: BTreeMap<u64, HullDigest>,
}

impl VizLogger {
    /// Logs the static scene (z-up world, table, obstacles), the UR5's capsule meshes at its
    /// home pose (`seq` 0) and the blueprint.
    pub fn try_new(rec: RecordingStream, scene: &Scene) -> Result<VizLogger, VizError> {
        let robot = RobotModel::try_ur5()?;
        Self::try_with_robot(rec, scene, robot)
    }

    /// [`VizLogger::try_new`] with another robot description.
    pub fn try_with_robot(rec: RecordingStream, scene: &Scene, robot: RobotModel) -> Result<VizLogger, VizError> {
        let kinematics = Kinematics::try_new(&robot)?;
        let meshes = scene.try_tessellate_objects()?;
        let viz = VizLogger {
            rec,
            scene: scene.clone(),
            meshes,
            kinematics,
            robot,
            logged: BTreeMap::new(),
            current: None,
            frame_visible: BTreeSet::new(),
            feedback_seen: BTreeSet::new(),
            sim_objects_logged: BTreeSet::new(),
            hull_digests: BTreeMap::new(),
        };
        send_blueprint(&viz.rec, &Camera::for_scene(scene))?;
        viz.log_static_scene()?;
        // The robot stands at home from the start of the session and of the simulation.
        viz.at_seq(0, 0);
        viz.rec.set_duration_secs(TIMELINE_SIM, 0.0);
        let home = viz.robot.home_rad;
        viz.log_robot_joints(&home)?;
        Ok(viz)
    }

    /// The entity paths that currently hold hierarchy data (objects, hulls, flags), ascending.
    pub fn shown_paths(&self) -> impl Iterator<Item = &str> {
        self.logged.keys().map(String::as_str)
    }

    /// The [`HullDigest`] of the hulls logged for each state seq (the last set logged for it).
    pub fn hull_digests(&self) -> &BTreeMap<u64, HullDigest> {
        &self.hull_digests
    }

    /// The recording stream.
    pub fn recording(&self) -> &RecordingStream {
        &self.rec
    }

    /// Blocks until everything logged so far has reached the sink.
    pub fn flush(&self) -> Result<(), VizError> {
        self.rec.flush_blocking().map_err(|e| VizError::Flush(e.to_string()))
    }

    fn at_seq(&self, seq: u64, time_ns: u64) {
        self.rec.reset_time();
        self.rec.set_time_sequence(TIMELINE_SEQ, seq as i64);
        self.rec.set_duration_secs(TIMELINE_SESSION, time_ns as f64 * 1e-9);
    }

    fn at_sim(&self, sim_time_secs: f64) {
        self.rec.reset_time();
        self.rec.set_duration_secs(TIMELINE_SIM, sim_time_secs);
    }

    fn log_static_scene(&self) -> Result<(), VizError> {
        let rec = &self.rec;
        rec.log_static(paths::WORLD, &re_sdk_types::archetypes::ViewCoordinates::RIGHT_HAND_Z_UP())?;
        let t = &self.scene.table;
        let thickness_m = 0.02;
        rec.log_static(
            paths::TABLE,
            &re_sdk_types::archetypes::Boxes3D::from_centers_and_half_sizes(
                [[t.center_m[0] as f32, t.center_m[1] as f32, -(thickness_m as f32) / 2.0]],
                [[t.size_m[0] as f32 / 2.0, t.size_m[1] as f32 / 2.0, thickness_m as f32 / 2.0]],
            )
            .with_colors([re_sdk_types::components::Color::from(style::TABLE)])
            .with_fill_mode(re_sdk_types::components::FillMode::Solid),
        )?;
        for ob in &self.scene.obstacles {
            let path = format!("{}/{}", paths::OBSTACLES, paths::part(&ob.name));
            rec.log_static(path.as_str(), &transform(ob.pose.translation, ob.pose.rotation))?;
            rec.log_static(
                path.as_str(),
                &re_sdk_types::archetypes::Boxes3D::from_half_sizes([ob.half_extents_m.map(|x| x as f32)])
                    .with_colors([re_sdk_types::components::Color::from(style::OBSTACLE)])
                    .with_fill_mode(re_sdk_types::components::FillMode::Solid)
                    .with_labels([ob.name.as_str()]),
            )?;
        }
        // The robot's capsules, fixed in their DH frames.
        let mut by_frame: BTreeMap<usize, Vec<&tandem_robot::robot::CapsuleSpec>> = BTreeMap::new();
        for c in self.robot.all_capsules() {
            by_frame.entry(c.frame).or_default().push(c);
        }
        for (frame, caps) in by_frame {
            let path = format!("{}/link_{frame}", paths::ROBOT);
            let starts: Vec<[f32; 3]> = caps.iter().map(|c| c.a_m.map(|x| x as f32)).collect();
            let mut lengths = Vec::new();
            let mut rotations = Vec::new();
            for c in &caps {
                let d = c.b() - c.a();
                lengths.push(d.length() as f32);
                let r = if d.length() > 0.0 { DQuat::from_rotation_arc(DVec3::Z, d.normalize()) } else { DQuat::IDENTITY };
                rotations.push(quat(r));
            }
            rec.log_static(
                path.as_str(),
                &re_sdk_types::archetypes::Capsules3D::from_lengths_and_radii(lengths, caps.iter().map(|c| c.radius_m as f32))
                    .with_translations(starts)
                    .with_quaternions(rotations)
                    .with_colors(caps.iter().map(|c| {
                        re_sdk_types::components::Color::from(if c.finger { style::ROBOT_TOOL } else { style::ROBOT })
                    }))
                    .with_fill_mode(re_sdk_types::components::FillMode::Solid),
            )?;
        }
        Ok(())
    }

    /// Sets the UR5's link transforms for joint values `q` at the current time.
    fn log_robot_joints(&self, q: &Joints) -> Result<(), VizError> {
        let frames = self.kinematics.fk_frames(q);
        for (i, f) in frames.iter().enumerate() {
            self.rec.log(format!("{}/link_{i}", paths::ROBOT), &affine_transform(f))?;
        }
        let tcp = self.kinematics.fk_tcp(q);
        self.rec.log(
            format!("{}/tcp", paths::ROBOT),
            &re_sdk_types::archetypes::Points3D::new([v3(tcp.translation)]).with_radii([0.006]).with_colors([re_sdk_types::components::Color::from(style::TCP)]),
        )?;
        Ok(())
    }

    /// Logs the hierarchy after event `seq` (at session time `time_ns`) with its hulls: every
    /// object under its group, each group's hull in its mode's style (hidden ones at
    /// `world/hidden/…`), and a flag on each object lying inside a hull it does not belong to.
    /// Only what changed since the last call is sent.
    pub fn log_state(&mut self, seq: u64, time_ns: u64, state: &State, hulls: &HullSet) -> Result<(), VizError> {
        if state.objects().len() != self.scene.objects.len() {
            return Err(VizError::Input(format!(
                "the state has {} objects but the scene {:?} has {}: it is not a state of this scene",
                state.objects().len(),
                self.scene.name,
                self.scene.objects.len()
            )));
        }
        self.hull_digests.insert(seq, HullDigest::of_set(hulls));
        self.current = Some(Current { seq, time_ns, state: state.clone(), hulls: hulls.clone() });
        self.sync()
    }

    /// Whether a group's hull is shown: roots always; a nested hull while the last frame's
    /// grammar output showed it (a controller inside its parent, or held).
    fn hull_visible(&self, state: &State, g: GroupId) -> bool {
        match state.group(g) {
            Some(group) => group.parent.is_none() || self.frame_visible.contains(&g),
            None => false,
        }
    }

    /// Logs the difference between what should be shown and what was logged.
    fn sync(&mut self) -> Result<(), VizError> {
        let Some(cur) = self.current.take() else { return Ok(()) };
        let result = self.sync_with(&cur);
        self.current = Some(cur);
        result
    }

    fn sync_with(&mut self, cur: &Current) -> Result<(), VizError> {
        let state = &cur.state;
        let mut want: BTreeMap<String, Item> = BTreeMap::new();
        let flagged = intruders(state, &cur.hulls);
        let flag_of: BTreeMap<usize, GroupId> = flagged.iter().map(|f| (f.object, f.hull)).collect();
        for (i, o) in state.objects().iter().enumerate() {
            let Some(path) = paths::object_path(state, i) else { continue };
            let is_flagged = flag_of.contains_key(&i);
            if let Some(g) = flag_of.get(&i) {
                want.insert(format!("{path}/flag"), Item::Flag(format!("{} lies inside group {}'s hull but is not in it", o.name, g.0)));
            }
            want.insert(
                path,
                Item::Object(ObjectItem { index: i, pose: pose_bits(o.pose.translation, o.pose.rotation), flagged: is_flagged }),
            );
        }
        for (&id, h) in &cur.hulls.hulls {
            let g = GroupId(id);
            let Some(group) = state.group(g) else { continue };
            let path = if self.hull_visible(state, g) { paths::hull_path(state, g) } else { paths::hidden_hull_path(state, g) };
            let Some(path) = path else { continue };
            want.insert(path, Item::Hull(HullItem { fingerprint: h.fingerprint, mode: group.mode }));
        }
        self.at_seq(cur.seq, cur.time_ns);
        // Clears first, so that a path that changes kind is cleared before it is relogged.
        let gone: Vec<String> =
            self.logged.keys().filter(|p| !want.contains_key(*p)).cloned().collect();
        for p in gone {
            self.rec.log(p.as_str(), &re_sdk_types::archetypes::Clear::flat())?;
            self.logged.remove(&p);
        }
        for (path, item) in want {
            let before = self.logged.get(&path);
            if before == Some(&item) {
                continue;
            }
            match &item {
                Item::Object(o) => {
                    let same_look = matches!(before, Some(Item::Object(b)) if b.index == o.index && b.flagged == o.flagged);
                    let obj = &state.objects()[o.index];
                    self.rec.log(path.as_str(), &transform(obj.pose.translation, obj.pose.rotation))?;
                    if !same_look {
                        let color = if o.flagged {
                            style::FLAGGED
                        } else if obj.group.is_some() {
                            style::MEMBER
                        } else {
                            style::UNGROUPED
                        };
                        if let Some(mesh) = self.meshes.get(o.index) {
                            self.rec.log(path.as_str(), &flat_mesh(&mesh.vertices, &mesh.triangles, color))?;
                        }
                    }
                }
                Item::Hull(hi) => {
                    let Some(g) = cur.hulls.hulls.values().find(|g| g.fingerprint == hi.fingerprint) else { continue };
                    if matches!(before, Some(Item::Hull(_))) {
                        self.rec.log(path.as_str(), &re_sdk_types::archetypes::Clear::flat())?;
                    }
                    match hi.mode {
                        Mode::Relative => {
                            self.rec.log(
                                path.as_str(),
                                &flat_mesh(&g.hull.vertices, &g.hull.faces, style::RELATIVE_HULL),
                            )?;
                        }
                        Mode::Absolute => {
                            self.rec.log(
                                path.as_str(),
                                &re_sdk_types::archetypes::LineStrips3D::new(hull_edges(&g.hull))
                                    .with_colors([re_sdk_types::components::Color::from(style::ABSOLUTE_HULL)])
                                    .with_radii([re_sdk_types::components::Radius::new_ui_points(1.5)]),
                            )?;
                        }
                    }
                }
                Item::Flag(label) => {
                    self.rec.log(
                        path.as_str(),
                        &re_sdk_types::archetypes::Points3D::new([[0.0f32, 0.0, 0.0]])
                            .with_radii([0.008])
                            .with_colors([re_sdk_types::components::Color::from(style::FLAGGED)])
                            .with_labels([label.as_str()])
                            .with_show_labels(true),
                    )?;
                }
            }
            self.logged.insert(path, item);
        }
        Ok(())
    }

    /// Logs one journal event as a TextLog at `events` (timeline `seq` = the event's seq).
    pub fn log_event(&self, event: &EditEvent) -> Result<(), VizError> {
        self.log_event_text(event.seq, event.time_ns, &format!("#{} {}", event.seq, event.edit))
    }

    /// Logs a journal event's text (as [`VizLogger::log_event`] writes it) at `events`.
    pub fn log_event_text(&self, seq: u64, time_ns: u64, text: &str) -> Result<(), VizError> {
        self.at_seq(seq, time_ns);
        self.rec.log(paths::EVENTS, &re_sdk_types::archetypes::TextLog::new(text).with_level(re_sdk_types::components::TextLogLevel::INFO))?;
        Ok(())
    }

    /// Logs a refused command: `message` (in plain words) at `events/rejections` (WARN), as
    /// of state `seq`, from `hand` when known.
    pub fn log_rejection(&self, seq: u64, time_ns: u64, hand: Option<Hand>, message: &str) -> Result<(), VizError> {
        self.at_seq(seq, time_ns);
        let text = match hand {
            Some(h) => format!("refused ({} hand): {message}", h.as_str()),
            None => format!("refused: {message}"),
        };
        self.rec.log(paths::REJECTIONS, &re_sdk_types::archetypes::TextLog::new(text).with_level(re_sdk_types::components::TextLogLevel::WARN))?;
        Ok(())
    }

    /// Logs one controller frame interpreted against state `seq`: head, aim and grip poses,
    /// the selection ray of each tracked hand, and (from the grammar's `output`) what each hand
    /// holds or points at, new feedback messages, and which nested hulls are visible.
    pub fn log_frame(&mut self, seq: u64, frame: &ControllerFrame, output: Option<&FrameOutput>) -> Result<(), VizError> {
        self.at_seq(seq, frame.time_ns);
        let rec = &self.rec;
        rec.log(paths::HEAD, &transform(frame.head.translation, frame.head.rotation))?;
        for hand in Hand::BOTH {
            let hf = frame.hand(hand);
            let base = format!("{}/{}", paths::CONTROLLERS, hand.as_str());
            let color = re_sdk_types::components::Color::from(if hand == Hand::Left { style::LEFT } else { style::RIGHT });
            if hf.tracking.aim {
                let o = hf.ray_origin();
                let d = hf.ray_direction();
                let pressed = hf.trigger >= 0.5 || hf.squeeze >= 0.5;
                rec.log(
                    format!("{base}/ray"),
                    &re_sdk_types::archetypes::Arrows3D::from_vectors([v3(d * style::RAY_LENGTH_M)])
                        .with_origins([v3(o)])
                        .with_colors([color])
                        .with_radii([if pressed { 0.003 } else { 0.0015 }]),
                )?;
            } else {
                rec.log(format!("{base}/ray"), &re_sdk_types::archetypes::Clear::flat())?;
            }
            if hf.tracking.grip {
                rec.log(format!("{base}/grip"), &transform(hf.grip.translation, hf.grip.rotation))?;
                rec.log(
                    format!("{base}/grip"),
                    &re_sdk_types::archetypes::Boxes3D::from_half_sizes([[0.02f32, 0.03, 0.05]]).with_colors([color]),
                )?;
            } else {
                rec.log(format!("{base}/grip"), &re_sdk_types::archetypes::Clear::flat())?;
            }
            if let Some(out) = output {
                let i = hand.index();
                let label = match &out.held[i] {
                    HeldView::Object { name } => Some(format!("{} holds {name}", hand.as_str())),
                    HeldView::Hull { group } => Some(format!("{} holds group {}'s hull", hand.as_str(), group.0)),
                    HeldView::Nothing => match (&out.hover[i].object, out.hover[i].hull) {
                        (Some(o), _) => Some(format!("{} points at {o}", hand.as_str())),
                        (None, Some(g)) => Some(format!("{} points at group {}'s hull", hand.as_str(), g.0)),
                        (None, None) => None,
                    },
                };
                match label {
                    Some(text) => rec.log(
                        format!("{base}/selection"),
                        &re_sdk_types::archetypes::Points3D::new([v3(hf.grip.translation)])
                            .with_radii([0.004])
                            .with_colors([color])
                            .with_labels([text])
                            .with_show_labels(true),
                    )?,
                    None => rec.log(format!("{base}/selection"), &re_sdk_types::archetypes::Clear::flat())?,
                }
            }
        }
        if let Some(out) = output {
            for f in &out.feedback {
                let key = (f.hand.index(), f.message.clone(), f.until_ns);
                if self.feedback_seen.insert(key) {
                    self.rec.log(
                        paths::FEEDBACK,
                        &re_sdk_types::archetypes::TextLog::new(format!("{} hand: {}", f.hand.as_str(), f.message))
                            .with_level(re_sdk_types::components::TextLogLevel::INFO),
                    )?;
                }
            }
            self.feedback_seen.retain(|(_, _, until)| *until >= frame.time_ns);
            let visible: BTreeSet<GroupId> = out.visible_hulls.iter().copied().collect();
            if visible != self.frame_visible {
                self.frame_visible = visible;
                if let Some(cur) = self.current.as_mut() {
                    // Visibility changes at this frame's time, not the state's.
                    cur.seq = seq.max(cur.seq);
                    cur.time_ns = frame.time_ns.max(cur.time_ns);
                }
                self.sync()?;
            }
        }
        Ok(())
    }

    /// Logs a plan as of state `seq` (also at `sim_time` 0, so it shows on both timelines):
    /// the handling order as numbered labels at the objects' final positions with arrows from
    /// each to the next, the end-effector (TCP) path of each segment as a line strip (transit,
    /// transfer and return in their own colours), and the final object poses as ghosts.
    pub fn log_plan(&self, seq: u64, time_ns: u64, plan: &Plan) -> Result<(), VizError> {
        self.rec.reset_time();
        self.rec.set_time_sequence(TIMELINE_SEQ, seq as i64);
        self.rec.set_duration_secs(TIMELINE_SESSION, time_ns as f64 * 1e-9);
        self.rec.set_duration_secs(TIMELINE_SIM, 0.0);
        let rec = &self.rec;
        let final_of = |name: &str| plan.object_poses.iter().find(|p| p.object == name).map(|p| p.pose);
        let mut order_points = Vec::new();
        let mut order_labels = Vec::new();
        for (k, name) in plan.order.iter().enumerate() {
            if let Some(p) = final_of(name) {
                order_points.push(v3(p.translation + DVec3::Z * 0.03));
                order_labels.push(format!("{}. {name}", k + 1));
            }
        }
        rec.log(
            format!("{}/order", paths::PLAN),
            &re_sdk_types::archetypes::Points3D::new(order_points.clone())
                .with_radii([0.005])
                .with_colors([re_sdk_types::components::Color::from(style::ORDER)])
                .with_labels(order_labels)
                .with_show_labels(true),
        )?;
        let origins: Vec<[f32; 3]> = order_points.iter().take(order_points.len().saturating_sub(1)).copied().collect();
        let vectors: Vec<[f32; 3]> = order_points
            .windows(2)
            .map(|w| [w[1][0] - w[0][0], w[1][1] - w[0][1], w[1][2] - w[0][2]])
            .collect();
        rec.log(
            format!("{}/arrows", paths::PLAN),
            &re_sdk_types::archetypes::Arrows3D::from_vectors(vectors).with_origins(origins).with_colors([re_sdk_types::components::Color::from(style::ORDER)]),
        )?;
        for (k, seg) in plan.segments.iter().enumerate() {
            let strip = self.tcp_path(&seg.trajectory.waypoints);
            let (kind, color) = match seg.kind {
                SegmentKind::Transit => ("transit", style::TRANSIT),
                SegmentKind::Transfer => ("transfer", style::TRANSFER),
                SegmentKind::Return => ("return", style::RETURN),
            };
            rec.log(
                format!("{}/paths/{k:02}_{kind}_{}", paths::PLAN, paths::part(&seg.object)),
                &re_sdk_types::archetypes::LineStrips3D::new([strip])
                    .with_colors([re_sdk_types::components::Color::from(color)])
                    .with_radii([re_sdk_types::components::Radius::new_ui_points(2.0)]),
            )?;
        }
        for op in &plan.object_poses {
            let Some(i) = self.scene.object_index(&op.object) else { continue };
            let Some(mesh) = self.meshes.get(i) else { continue };
            let path = format!("{}/targets/{}", paths::PLAN, paths::part(&op.object));
            rec.log(path.as_str(), &transform(op.pose.translation, op.pose.rotation))?;
            rec.log(path.as_str(), &flat_mesh(&mesh.vertices, &mesh.triangles, style::TARGET))?;
        }
        rec.log(
            paths::PLAN_LOG,
            &re_sdk_types::archetypes::TextLog::new(format!(
                "plan: order {}; {} segments, {:.1} s of motion",
                plan.order.join(" → "),
                plan.segments.len(),
                plan.total_duration_secs
            ))
            .with_level(re_sdk_types::components::TextLogLevel::INFO),
        )?;
        Ok(())
    }

    /// The TCP positions along joint-space waypoints (each edge sampled).
    fn tcp_path(&self, waypoints: &[Joints]) -> Vec<[f32; 3]> {
        let mut out = Vec::new();
        for (i, w) in waypoints.iter().enumerate() {
            if i == 0 {
                out.push(v3(self.kinematics.fk_tcp(w).translation));
                continue;
            }
            let prev = &waypoints[i - 1];
            for s in 1..=PATH_SAMPLES_PER_EDGE {
                let t = s as f64 / PATH_SAMPLES_PER_EDGE as f64;
                let q: Joints = std::array::from_fn(|j| prev[j] + (w[j] - prev[j]) * t);
                out.push(v3(self.kinematics.fk_tcp(&q).translation));
            }
        }
        out
    }

    /// Logs why there is no plan (ERROR at `events/plan`, as of state `seq`). No plan is drawn.
    pub fn log_plan_failure(&self, seq: u64, time_ns: u64, reason: &str) -> Result<(), VizError> {
        self.at_seq(seq, time_ns);
        self.rec.log(
            paths::PLAN_LOG,
            &re_sdk_types::archetypes::TextLog::new(format!("no plan: {reason}")).with_level(re_sdk_types::components::TextLogLevel::ERROR),
        )?;
        Ok(())
    }

    /// Logs one simulator state at `sim_time_secs` (timeline `sim_time`): the UR5's link
    /// transforms for `joints_rad`, and each object's pose (`(name, pose)`, names of this
    /// logger's scene) at `world/sim/objects/<name>`.
    pub fn log_sim_state(
        &mut self,
        sim_time_secs: f64,
        joints_rad: &Joints,
        objects: &[(&str, tandem_journal::Pose)],
    ) -> Result<(), VizError> {
        self.at_sim(sim_time_secs);
        self.log_robot_joints(joints_rad)?;
        for (name, pose) in objects {
            let index = self
                .scene
                .object_index(name)
                .ok_or_else(|| VizError::Input(format!("the simulator reports {name:?}, which is not in the scene {:?}", self.scene.name)))?;
            let path = format!("{}/{}", paths::SIM_OBJECTS, paths::part(name));
            self.rec.log(path.as_str(), &transform(pose.translation, pose.rotation))?;
            if !self.sim_objects_logged.contains(*name) {
                if let Some(mesh) = self.meshes.get(index) {
                    self.rec.log(path.as_str(), &flat_mesh(&mesh.vertices, &mesh.triangles, style::SIM_OBJECT))?;
                }
                self.sim_objects_logged.insert((*name).to_string());
            }
        }
        Ok(())
    }

    /// Logs a simulator message (at `events/sim`, on `sim_time`), e.g. the final report.
    pub fn log_sim_message(&self, sim_time_secs: f64, message: &str, ok: bool) -> Result<(), VizError> {
        self.at_sim(sim_time_secs);
        let level = if ok { re_sdk_types::components::TextLogLevel::INFO } else { re_sdk_types::components::TextLogLevel::ERROR };
        self.rec.log(paths::SIM_LOG, &re_sdk_types::archetypes::TextLog::new(message).with_level(level))?;
        Ok(())
    }
}

#[cfg(test)]
mod tests;
