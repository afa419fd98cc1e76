//! `tandem journal foxglove IN OUT [--no-plan] [--seed N]`: a derived copy of a journal that
//! Foxglove's 3D panel draws. Every record of IN is copied unchanged (so the copy verifies
//! and replays like the original), and two channels are added:
//!
//! - `/tandem/scene` (`foxglove.SceneUpdate`, JSON): after each edit event the objects at their
//!   authored poses (coloured by their group's mode), the group hulls from the hull library
//!   (relative: translucent triangles, absolute: a line list of the hull's edges), and at the
//!   export the plan's tool paths (TCP positions along each segment); at the start, the two
//!   selection rays and the head, locked to their frames;
//! - `/tandem/tf` (`foxglove.FrameTransform`, JSON): per raw frame, `world` → `head`,
//!   `left_aim` and `right_aim`, which the rays follow.
//!
//! The JSON Schemas are Foxglove's own (assets/foxglove, from npm `@foxglove/schemas` 2.1.0).
//! IN is only read; the hierarchy's journal stays byte-identical.

use std::collections::{BTreeMap, BTreeSet};
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use glam::{DQuat, DVec3};
use mcap::records::{MessageHeader, Metadata, Record};
use serde_json::{json, Value};
use tandem_hull::Hull;
use tandem_journal::journal::format::{EDIT_TOPIC, FRAME_TOPIC, PROFILE};
use tandem_journal::journal::scan::scan;
use tandem_journal::{Journal, Mode, Pose, Scene, State, TriMesh};
use tandem_xr::FrameRecord;

/// Foxglove's JSON Schema of `foxglove.SceneUpdate` (npm `@foxglove/schemas` 2.1.0).
pub const SCENE_UPDATE_SCHEMA: &str = include_str!("../../../assets/foxglove/SceneUpdate.json");
/// Foxglove's JSON Schema of `foxglove.FrameTransform` (same package).
pub const FRAME_TRANSFORM_SCHEMA: &str =
    include_str!("../../../assets/foxglove/FrameTransform.json");
/// Where the schemas come from.
pub const SCHEMA_SOURCE: &str = "npm @foxglove/schemas 2.1.0 dist/jsonschema";
/// The scene channel.
pub const SCENE_TOPIC: &str = "/tandem/scene";
/// The transform channel.
pub const TF_TOPIC: &str = "/tandem/tf";
/// The fixed frame: the z-up world with its origin at the robot base.
pub const WORLD: &str = "world";
/// Metadata record of the derived copy.
pub const META_FOXGLOVE: &str = "tandem.foxglove";
/// Length of the drawn selection rays (m).
pub const RAY_LENGTH_M: f64 = 1.0;
/// TCP samples per joint-space edge of a tool path.
const PATH_SAMPLES_PER_EDGE: usize = 8;

/// Arguments of `tandem journal foxglove`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The journal (.mcap), only read.
    pub input: PathBuf,
    /// The derived copy to write.
    pub output: PathBuf,
    /// Leave out the plan's tool paths (no planning).
    #[arg(long)]
    pub no_plan: bool,
    /// Seed of the planner for the tool paths (as `tandem plan --seed`).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
}

fn v3(v: DVec3) -> Value {
    json!({ "x": v.x, "y": v.y, "z": v.z })
}

fn quat(q: DQuat) -> Value {
    json!({ "x": q.x, "y": q.y, "z": q.z, "w": q.w })
}

fn pose(p: &Pose) -> Value {
    json!({ "position": v3(p.translation), "orientation": quat(p.rotation) })
}

fn identity() -> Value {
    pose(&Pose::IDENTITY)
}

fn color(rgba: [f64; 4]) -> Value {
    json!({ "r": rgba[0], "g": rgba[1], "b": rgba[2], "a": rgba[3] })
}

fn stamp(ns: u64) -> Value {
    json!({ "sec": ns / 1_000_000_000, "nsec": ns % 1_000_000_000 })
}

const RELATIVE: [f64; 4] = [1.0, 0.55, 0.1, 0.25];
const ABSOLUTE: [f64; 4] = [0.15, 0.45, 1.0, 1.0];
const UNGROUPED: [f64; 4] = [0.6, 0.6, 0.6, 1.0];
const TOOL_PATH: [f64; 4] = [0.1, 0.75, 0.3, 1.0];

/// The parts of one scene entity (every primitive list the schema requires, empty if unused).
#[derive(Default)]
struct Parts {
    lines: Vec<Value>,
    triangles: Vec<Value>,
    spheres: Vec<Value>,
    texts: Vec<Value>,
}

fn entity(
    id: &str,
    frame: &str,
    ns: u64,
    frame_locked: bool,
    metadata: &[(&str, String)],
    p: Parts,
) -> Value {
    let meta: Vec<Value> = metadata
        .iter()
        .map(|(k, v)| json!({ "key": k, "value": v }))
        .collect();
    json!({
        "timestamp": stamp(ns), "frame_id": frame, "id": id, "lifetime": { "sec": 0, "nsec": 0 },
        "frame_locked": frame_locked, "metadata": meta,
        "arrows": [], "cubes": [], "spheres": p.spheres, "cylinders": [], "lines": p.lines,
        "triangles": p.triangles, "texts": p.texts, "models": []
    })
}

fn line(kind: u8, points: Vec<Value>, thickness: f64, rgba: [f64; 4]) -> Value {
    json!({ "type": kind, "pose": identity(), "thickness": thickness, "scale_invariant": true,
            "points": points, "color": color(rgba), "colors": [], "indices": [] })
}

const LINE_STRIP: u8 = 0;
const LINE_LIST: u8 = 2;

fn triangles(at: &Pose, vertices: &[DVec3], faces: &[[u32; 3]], rgba: [f64; 4]) -> Value {
    let indices: Vec<u32> = faces.iter().flatten().copied().collect();
    json!({ "pose": pose(at), "points": vertices.iter().map(|v| v3(*v)).collect::<Vec<_>>(),
            "color": color(rgba), "colors": [], "indices": indices })
}

/// The edges of a hull, leaving out those between two coplanar triangles (the diagonals of a
/// flat facet), as line-list points.
fn hull_edges(h: &Hull) -> Vec<Value> {
    let mut faces_of: BTreeMap<(u32, u32), Vec<usize>> = BTreeMap::new();
    for (f, t) in h.faces.iter().enumerate() {
        for (a, b) in [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])] {
            faces_of.entry((a.min(b), a.max(b))).or_default().push(f);
        }
    }
    let normal = |f: usize| {
        let [a, b, c] = h.faces[f].map(|i| h.vertices[i as usize]);
        (b - a).cross(c - a).normalize_or_zero()
    };
    let mut out = Vec::new();
    for ((a, b), fs) in faces_of {
        let flat = fs.len() == 2 && normal(fs[0]).dot(normal(fs[1])) > 1.0 - 1e-9;
        if !flat {
            out.push(v3(h.vertices[a as usize]));
            out.push(v3(h.vertices[b as usize]));
        }
    }
    out
}

/// Builds the scene messages of a journal's states.
struct SceneBuilder {
    scene: Scene,
    meshes: Vec<TriMesh>,
    hulls: tandem_viz::hulls::SceneHulls,
    shown_hulls: BTreeSet<u32>,
}

impl SceneBuilder {
    fn try_new(scene: &Scene, padding: tandem_hull::GroupPadding) -> anyhow::Result<SceneBuilder> {
        let meshes = scene.try_tessellate_objects()?;
        let hulls = tandem_viz::hulls::SceneHulls::try_new(scene, padding).context("preparing the hulls")?;
        Ok(SceneBuilder {
            scene: scene.clone(),
            meshes,
            hulls,
            shown_hulls: BTreeSet::new(),
        })
    }

    /// The rays and the head, locked to the frames `/tandem/tf` moves.
    fn controllers(&self, ns: u64) -> Vec<Value> {
        let mut out = Vec::new();
        for (hand, rgba) in [
            ("left", [0.3, 0.6, 1.0, 1.0]),
            ("right", [1.0, 0.5, 0.2, 1.0]),
        ] {
            let ray = line(
                LINE_LIST,
                vec![v3(DVec3::ZERO), v3(DVec3::new(0.0, 0.0, -RAY_LENGTH_M))],
                2.0,
                rgba,
            );
            let tip =
                json!({ "pose": identity(), "size": v3(DVec3::splat(0.02)), "color": color(rgba) });
            let frame = format!("{hand}_aim");
            out.push(entity(
                &format!("ray/{hand}"),
                &frame,
                ns,
                true,
                &[],
                Parts {
                    lines: vec![ray],
                    spheres: vec![tip],
                    ..Parts::default()
                },
            ));
        }
        let head = json!({ "pose": identity(), "size": v3(DVec3::splat(0.12)), "color": color([0.8, 0.8, 0.8, 0.5]) });
        out.push(entity(
            "head",
            "head",
            ns,
            true,
            &[],
            Parts {
                spheres: vec![head],
                ..Parts::default()
            },
        ));
        out
    }

    /// The objects and hulls of a state (and deletions of hulls gone since the last one).
    fn state_update(&mut self, state: &State, ns: u64) -> anyhow::Result<(Vec<Value>, Vec<Value>)> {
        let mut entities = Vec::new();
        for (i, o) in state.objects().iter().enumerate() {
            let g = o.group.and_then(|g| state.group(g));
            let rgba = match g.map(|g| g.mode) {
                None => UNGROUPED,
                Some(Mode::Relative) => [1.0, 0.55, 0.1, 1.0],
                Some(Mode::Absolute) => ABSOLUTE,
            };
            let mesh = &self.meshes[i];
            let group = g
                .map(|g| g.id.0.to_string())
                .unwrap_or_else(|| "none".into());
            let tris = triangles(&o.pose, &mesh.vertices, &mesh.triangles, rgba);
            entities.push(entity(
                &format!("object/{}", o.name),
                WORLD,
                ns,
                false,
                &[("group", group)],
                Parts {
                    triangles: vec![tris],
                    ..Parts::default()
                },
            ));
        }
        let set = self
            .hulls
            .try_update(state)
            .context("computing the group hulls")?;
        let mut now = BTreeSet::new();
        for (id, gh) in &set.hulls {
            let Some(g) = state.group(tandem_journal::GroupId(*id)) else {
                continue;
            };
            now.insert(*id);
            let parts = match g.mode {
                Mode::Relative => Parts {
                    triangles: vec![triangles(
                        &Pose::IDENTITY,
                        &gh.hull.vertices,
                        &gh.hull.faces,
                        RELATIVE,
                    )],
                    ..Parts::default()
                },
                Mode::Absolute => Parts {
                    lines: vec![line(LINE_LIST, hull_edges(&gh.hull), 1.5, ABSOLUTE)],
                    ..Parts::default()
                },
            };
            let meta = [
                ("mode", g.mode.as_str().to_string()),
                ("depth", state.depth(g.id).to_string()),
            ];
            entities.push(entity(
                &format!("hull/{id}"),
                WORLD,
                ns,
                false,
                &meta,
                parts,
            ));
        }
        let deletions = self
            .shown_hulls
            .difference(&now)
            .map(|id| json!({ "timestamp": stamp(ns), "type": 0, "id": format!("hull/{id}") }))
            .collect();
        self.shown_hulls = now;
        Ok((entities, deletions))
    }

    /// The plan's tool paths for an exported state, one line strip per segment.
    fn tool_paths(&self, state: &State, seed: u64, ns: u64) -> anyhow::Result<Vec<Value>> {
        let problem =
            tandem_robot::spec::try_problem(&self.scene, state).context("the assembly spec")?;
        let plan = tandem_planner::plan::try_plan_ur5(&problem, seed).context("planning")?;
        let kin = tandem_robot::Kinematics::try_ur5().context("the UR5 kinematics")?;
        let mut out = Vec::new();
        for (i, s) in plan.segments.iter().enumerate() {
            let w = &s.trajectory.waypoints;
            let mut pts = Vec::new();
            for (k, q) in w.iter().enumerate() {
                if k == 0 {
                    pts.push(v3(kin.fk_tcp(q).translation));
                    continue;
                }
                let prev = &w[k - 1];
                for n in 1..=PATH_SAMPLES_PER_EDGE {
                    let t = n as f64 / PATH_SAMPLES_PER_EDGE as f64;
                    let qt: tandem_robot::Joints =
                        std::array::from_fn(|j| prev[j] + (q[j] - prev[j]) * t);
                    pts.push(v3(kin.fk_tcp(&qt).translation));
                }
            }
            let meta = [
                ("object", s.object.clone()),
                ("kind", format!("{:?}", s.kind).to_lowercase()),
            ];
            out.push(entity(
                &format!("plan/segment/{i:03}"),
                WORLD,
                ns,
                false,
                &meta,
                Parts {
                    lines: vec![line(LINE_STRIP, pts, 2.0, TOOL_PATH)],
                    ..Parts::default()
                },
            ));
        }
        Ok(out)
    }
}

fn scene_update(entities: Vec<Value>, deletions: Vec<Value>) -> serde_json::Result<Vec<u8>> {
    serde_json::to_vec(&json!({ "deletions": deletions, "entities": entities }))
}

fn transform(child: &str, p: &Pose, ns: u64) -> serde_json::Result<Vec<u8>> {
    let v = json!({ "timestamp": stamp(ns), "parent_frame_id": WORLD, "child_frame_id": child,
                    "translation": v3(p.translation), "rotation": quat(p.rotation) });
    serde_json::to_vec(&v)
}

/// What the copy holds.
#[derive(Debug, Default)]
struct Written {
    copied: u64,
    scenes: u64,
    transforms: u64,
    tool_paths: usize,
}

/// Runs `tandem journal foxglove`.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    if let (Ok(a), Ok(b)) = (
        std::fs::canonicalize(&args.input),
        std::fs::canonicalize(&args.output),
    ) {
        anyhow::ensure!(
            a != b,
            "OUT must be another file than IN: the journal itself is never changed"
        );
    }
    let journal =
        Journal::open(&args.input).with_context(|| format!("reading {}", args.input.display()))?;
    let bytes =
        std::fs::read(&args.input).with_context(|| format!("reading {}", args.input.display()))?;
    let tmp = args.output.with_extension("mcap.part");
    let written = write_copy(&journal, &bytes, &args, &tmp).inspect_err(|_| {
        let _ = std::fs::remove_file(&tmp);
    })?;
    std::fs::rename(&tmp, &args.output)
        .with_context(|| format!("writing {}", args.output.display()))?;
    println!(
        "{} → {}: {} records copied; {} scene updates on {SCENE_TOPIC}, {} transforms on {TF_TOPIC}, {} tool paths",
        args.input.display(),
        args.output.display(),
        written.copied,
        written.scenes,
        written.transforms,
        written.tool_paths
    );
    Ok(ExitCode::SUCCESS)
}

fn write_copy(
    journal: &Journal,
    bytes: &[u8],
    args: &Args,
    out: &std::path::Path,
) -> anyhow::Result<Written> {
    let scanned = scan(bytes).map_err(|e| anyhow::anyhow!("{}: {e}", args.input.display()))?;
    let file = std::fs::File::create(out).with_context(|| format!("creating {}", out.display()))?;
    let mut w = mcap::WriteOptions::new()
        .profile(PROFILE)
        .library(format!(
            "tandem {} (journal foxglove)",
            env!("CARGO_PKG_VERSION")
        ))
        .use_chunks(false)
        .compression(None)
        .create(std::io::BufWriter::new(file))?;
    // the hulls padded as the session's own (the padding its journal records)
    let padding = tandem_hull::padding_from_metadata(&journal.meta, &journal.scene)?;
    let mut builder = SceneBuilder::try_new(&journal.scene, padding)?;
    let mut state = journal.initial_state();
    let mut schemas: BTreeMap<u16, u16> = BTreeMap::new();
    let mut channels: BTreeMap<u16, (u16, String)> = BTreeMap::new();
    let mut derived: Option<(u16, u16)> = None;
    let mut n = Written::default();
    let mut scene_seq = 0u32;
    let mut tf_seq = 0u32;
    for rec in &scanned.records {
        match &rec.record {
            // the summary section after DataEnd repeats schemas and channels: the writer writes its own
            Record::DataEnd(_) => break,
            Record::Header(_) | Record::Footer(_) => continue,
            Record::Metadata(m) => w.write_metadata(m)?,
            Record::Schema { header, data } => {
                schemas.insert(
                    header.id,
                    w.add_schema(&header.name, &header.encoding, data)?,
                );
            }
            Record::Channel(c) => {
                let schema = *schemas
                    .get(&c.schema_id)
                    .with_context(|| format!("channel {} names an unknown schema", c.topic))?;
                channels.insert(
                    c.id,
                    (
                        w.add_channel(schema, &c.topic, &c.message_encoding, &c.metadata)?,
                        c.topic.clone(),
                    ),
                );
            }
            Record::Message { header, data } => {
                let (id, topic) = channels
                    .get(&header.channel_id)
                    .cloned()
                    .context("a message on an undeclared channel")?;
                w.write_to_known_channel(
                    &MessageHeader {
                        channel_id: id,
                        ..*header
                    },
                    data,
                )?;
                let ns = header.log_time;
                let (scene_ch, tf_ch) = match derived {
                    Some(d) => d,
                    None => {
                        let d = start_scene(&mut w, &mut builder, &state, &args.input, ns)?;
                        scene_seq += 1;
                        derived = Some(d);
                        d
                    }
                };
                if topic == EDIT_TOPIC {
                    let e: tandem_journal::EditEvent = serde_json::from_slice(data)?;
                    state
                        .try_apply(&e.edit)
                        .map_err(|r| anyhow::anyhow!("event {} does not apply: {r}", e.seq))?;
                    let (mut ents, dels) = builder.state_update(&state, ns)?;
                    if matches!(e.edit, tandem_journal::Edit::Export) && !args.no_plan {
                        match builder.tool_paths(&state, args.seed, ns) {
                            Ok(paths) => {
                                n.tool_paths = paths.len();
                                ents.extend(paths);
                            }
                            Err(err) => eprintln!("warning: no tool paths: {err:#}"),
                        }
                    }
                    scene_seq += 1;
                    w.write_to_known_channel(
                        &msg(scene_ch, scene_seq, ns),
                        &scene_update(ents, dels)?,
                    )?;
                } else if topic == FRAME_TOPIC {
                    let r: FrameRecord = serde_json::from_slice(data)?;
                    for (child, p) in [
                        ("head", &r.frame.head),
                        ("left_aim", &r.frame.left.aim),
                        ("right_aim", &r.frame.right.aim),
                    ] {
                        tf_seq += 1;
                        w.write_to_known_channel(
                            &msg(tf_ch, tf_seq, ns),
                            &transform(child, p, ns)?,
                        )?;
                    }
                }
            }
            _ => continue,
        }
        n.copied += 1;
    }
    if derived.is_none() {
        // a journal without messages: the scene at its start
        start_scene(&mut w, &mut builder, &state, &args.input, 0)?;
        scene_seq += 1;
    }
    n.scenes = u64::from(scene_seq);
    n.transforms = u64::from(tf_seq);
    w.finish()?;
    Ok(n)
}

fn msg(channel_id: u16, sequence: u32, ns: u64) -> MessageHeader {
    MessageHeader {
        channel_id,
        sequence,
        log_time: ns,
        publish_time: ns,
    }
}

/// Adds the derived channels and writes the first scene update (sequence 1): the controllers
/// and the initial state. Returns the scene and transform channel ids.
fn start_scene<W: std::io::Write + std::io::Seek>(
    w: &mut mcap::Writer<W>,
    builder: &mut SceneBuilder,
    state: &State,
    input: &std::path::Path,
    ns: u64,
) -> anyhow::Result<(u16, u16)> {
    let d = add_derived_channels(w, input)?;
    let (ents, dels) = builder.state_update(state, ns)?;
    let mut all = builder.controllers(ns);
    all.extend(ents);
    w.write_to_known_channel(&msg(d.0, 1, ns), &scene_update(all, dels)?)?;
    Ok(d)
}

fn add_derived_channels<W: std::io::Write + std::io::Seek>(
    w: &mut mcap::Writer<W>,
    input: &std::path::Path,
) -> anyhow::Result<(u16, u16)> {
    let mut meta = BTreeMap::new();
    meta.insert(
        "derived_from".to_string(),
        input
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default(),
    );
    meta.insert("schemas".to_string(), SCHEMA_SOURCE.to_string());
    meta.insert("fixed_frame".to_string(), WORLD.to_string());
    w.write_metadata(&Metadata {
        name: META_FOXGLOVE.into(),
        metadata: meta,
    })?;
    let s = w.add_schema(
        "foxglove.SceneUpdate",
        "jsonschema",
        SCENE_UPDATE_SCHEMA.as_bytes(),
    )?;
    let scene = w.add_channel(s, SCENE_TOPIC, "json", &BTreeMap::new())?;
    let t = w.add_schema(
        "foxglove.FrameTransform",
        "jsonschema",
        FRAME_TRANSFORM_SCHEMA.as_bytes(),
    )?;
    let tf = w.add_channel(t, TF_TOPIC, "json", &BTreeMap::new())?;
    Ok((scene, tf))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_cube_hull_draws_its_twelve_edges_without_facet_diagonals() {
        let pts: Vec<DVec3> = (0..8)
            .map(|i| DVec3::new((i & 1) as f64, ((i >> 1) & 1) as f64, ((i >> 2) & 1) as f64))
            .collect();
        let h = tandem_hull::try_convex_hull(&pts).expect("hull");
        assert_eq!(hull_edges(&h).len(), 24, "12 edges, two points each");
    }

    #[test]
    fn the_schemas_are_foxgloves() {
        let s: Value = serde_json::from_str(SCENE_UPDATE_SCHEMA).expect("json");
        assert_eq!(s["title"], "foxglove.SceneUpdate");
        let t: Value = serde_json::from_str(FRAME_TRANSFORM_SCHEMA).expect("json");
        assert_eq!(t["title"], "foxglove.FrameTransform");
    }
}
