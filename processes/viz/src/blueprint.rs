//! The viewer layout (blueprint): a 3D view of the world beside the event log.
//!
//! Rerun 0.36's Rust SDK has a blueprint API (`re_sdk::blueprint`: containers, views, panels),
//! but its `Spatial3DView` cannot set the camera (the eye-controls view property is not exposed
//! in Rust; Python has it). The parts are small on a large table, so the camera matters: this
//! module writes the same blueprint archetypes the SDK's API writes (containers, views, view
//! contents, panels, viewport) plus an `EyeControls3D` property for the main view, into a
//! blueprint stream, and sends it with `RecordingStream::send_blueprint`, exactly as
//! `re_sdk::blueprint::Blueprint::send` does.

use glam::DVec3;
use re_sdk_types::blueprint::archetypes::{
    ContainerBlueprint, EyeControls3D, PanelBlueprint, TimePanelBlueprint, ViewBlueprint, ViewContents,
    ViewportBlueprint,
};
use re_sdk_types::blueprint::components::{
    AutoLayout, AutoViews, ColumnShare, ContainerKind, Eye3DKind, IncludedContent, PanelState, QueryExpression,
    RootContainer, RowShare, TimelineName, ViewClass,
};
use re_sdk_types::components::Name;
use re_sdk_types::datatypes::{Bool, Float32};
use re_sdk::external::re_log_types::{BlueprintActivationCommand, LogMsg};
use re_sdk::RecordingStream;
use tandem_journal::Scene;

use crate::{paths, VizError, TIMELINE_SEQ};

/// Where the main 3D view's camera looks from and at (world, metres).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    /// The eye.
    pub position_m: DVec3,
    /// The point it looks at (and orbits around).
    pub look_target_m: DVec3,
}

impl Camera {
    /// A camera on the work area of `scene` and the robot: it looks at the centre of the box
    /// around the objects' start and authored positions and the robot base (the world
    /// origin), 0.15 m above the table, from the front right and above, far enough back that
    /// the parts, the plan's paths and the UR5 (reaching about 0.9 m up) are all in view.
    pub fn for_scene(scene: &Scene) -> Camera {
        let mut lo = DVec3::ZERO;
        let mut hi = DVec3::ZERO;
        for o in &scene.objects {
            for p in [o.start_pose.translation, o.authored_pose.translation] {
                lo = lo.min(p);
                hi = hi.max(p);
            }
        }
        if !(lo.is_finite() && hi.is_finite()) {
            lo = DVec3::ZERO;
            hi = DVec3::new(scene.table.center_m[0], scene.table.center_m[1], 0.0);
        }
        let mut target = (lo + hi) / 2.0;
        target.z = 0.15;
        let extent = (hi - lo).truncate().length().max(0.4);
        let direction = DVec3::new(0.62, -0.62, 0.48).normalize();
        Camera { position_m: target + direction * (1.5 * extent + 0.3), look_target_m: target }
    }
}

/// Fixed ids, so that the same recording carries the same blueprint.
const ROOT: [u8; 16] = *b"tandem-bp-root00";
const RIGHT: [u8; 16] = *b"tandem-bp-right0";
const WORLD_VIEW: [u8; 16] = *b"tandem-bp-world0";
const LOG_VIEW: [u8; 16] = *b"tandem-bp-events";
const ALL_VIEW: [u8; 16] = *b"tandem-bp-allhul";

/// A UUID's hyphenated lowercase form (as the viewer names blueprint entities).
fn uuid_string(b: &[u8; 16]) -> String {
    let h: String = b.iter().map(|x| format!("{x:02x}")).collect();
    format!("{}-{}-{}-{}-{}", &h[0..8], &h[8..12], &h[12..16], &h[16..20], &h[20..32])
}

fn view_path(id: &[u8; 16]) -> String {
    format!("view/{}", uuid_string(id))
}

fn container_path(id: &[u8; 16]) -> String {
    format!("container/{}", uuid_string(id))
}

fn v3(p: DVec3) -> [f32; 3] {
    [p.x as f32, p.y as f32, p.z as f32]
}

/// Sends the blueprint to `rec`: on the left a 3D view of `/world` without the hidden hulls
/// (camera `camera`), on the right the event log above a small 3D view that also shows the
/// hidden hulls (robot and plan left out); panels collapsed, the time panel on `seq`.
pub fn send_blueprint(rec: &RecordingStream, camera: &Camera) -> Result<(), VizError> {
    let app = rec
        .store_info()
        .map(|i| i.application_id().clone())
        .unwrap_or_else(|| re_sdk::ApplicationId::from("tandem"));
    let (bp, storage) = re_sdk::RecordingStreamBuilder::new(app)
        .recording_id("tandem-blueprint")
        .blueprint()
        .memory()?;
    bp.set_log_time_enabled(false);
    bp.set_log_tick_enabled(false);
    bp.set_time_sequence("blueprint", 0);
    let view = |id: &[u8; 16], class: &str, name: &str, origin: &str, contents: &[String]| -> Result<(), VizError> {
        bp.log(
            format!("{}/ViewContents", view_path(id)),
            &ViewContents::new(contents.iter().map(|q| QueryExpression(q.clone().into()))),
        )?;
        bp.log(
            view_path(id),
            &ViewBlueprint::new(ViewClass(class.into()))
                .with_display_name(Name(name.into()))
                .with_space_origin(origin),
        )?;
        Ok(())
    };
    view(
        &WORLD_VIEW,
        "3D",
        "world",
        "/world",
        &["+ /world/**".to_string(), format!("- /{}/**", paths::HIDDEN)],
    )?;
    bp.log(
        format!("{}/EyeControls3D", view_path(&WORLD_VIEW)),
        &EyeControls3D::new()
            .with_kind(Eye3DKind::Orbital)
            .with_position(v3(camera.position_m))
            .with_look_target(v3(camera.look_target_m))
            .with_eye_up([0.0f32, 0.0, 1.0]),
    )?;
    view(&LOG_VIEW, "TextLog", "events", "/events", &["+ /events/**".to_string()])?;
    view(
        &ALL_VIEW,
        "3D",
        "all hulls (hidden ones too)",
        "/world",
        &[
            format!("+ /{}/**", paths::GROUPS),
            format!("+ /{}/**", paths::HIDDEN),
            format!("+ /{}/**", paths::OBJECTS),
        ],
    )?;
    bp.log(
        container_path(&RIGHT),
        &ContainerBlueprint::new(ContainerKind::Vertical)
            .with_contents([
                IncludedContent(view_path(&LOG_VIEW).into()),
                IncludedContent(view_path(&ALL_VIEW).into()),
            ])
            .with_row_shares([RowShare(Float32(0.5)), RowShare(Float32(0.5))]),
    )?;
    bp.log(
        container_path(&ROOT),
        &ContainerBlueprint::new(ContainerKind::Horizontal)
            .with_contents([
                IncludedContent(view_path(&WORLD_VIEW).into()),
                IncludedContent(container_path(&RIGHT).into()),
            ])
            .with_col_shares([ColumnShare(Float32(0.66)), ColumnShare(Float32(0.34))]),
    )?;
    bp.log(
        "viewport",
        &ViewportBlueprint::new()
            .with_root_container(RootContainer(ROOT.into()))
            .with_auto_layout(AutoLayout(Bool(false)))
            .with_auto_views(AutoViews(Bool(false))),
    )?;
    bp.log("blueprint_panel", &PanelBlueprint::new().with_state(PanelState::Collapsed))?;
    bp.log("selection_panel", &PanelBlueprint::new().with_state(PanelState::Collapsed))?;
    bp.log(
        "time_panel",
        &TimePanelBlueprint::new()
            .with_state(PanelState::Collapsed)
            .with_timeline(TimelineName(TIMELINE_SEQ.into())),
    )?;
    bp.flush_blocking().map_err(|e| VizError::Flush(e.to_string()))?;
    let msgs = storage.take();
    let blueprint_id = msgs
        .iter()
        .find_map(|m| match m {
            LogMsg::SetStoreInfo(info) => Some(info.info.store_id.clone()),
            _ => None,
        })
        .ok_or_else(|| VizError::Flush("the blueprint stream produced no store info".into()))?;
    rec.send_blueprint(msgs, BlueprintActivationCommand { blueprint_id, make_active: true, make_default: true });
    Ok(())
}
