//! Rendering to a headset end to end: the system loader loads the test runtime through
//! XR_RUNTIME_JSON; tandem-xr's headset renderer creates its Vulkan instance and device through
//! the runtime (XR_KHR_vulkan_enable2), runs wgpu on them (lavapipe here), renders the
//! gear-train scene into the runtime's swapchain images and submits projection layers. The
//! runtime checks the layers and captures what each view shows; the test compares that with the
//! offscreen renderer's output for the same draw list and the same eyes.
#![allow(clippy::unwrap_used)]

mod common;

use std::path::Path;
use std::sync::Mutex;

use common::{crop, repo_root, runtime_manifest};
use tandem_openxr_test_runtime::session_file::SESSION_ENV;
use tandem_openxr_test_runtime::vulkan::{
    eye_poses, read_captured_frames, CAPTURE_ENV, EYE_FOV_RAD, VIEW_SIZE_ENV,
};
use tandem_xr::render::gpu::{Image, StereoRenderer};
use tandem_xr::render::headset::{FrameStep, HeadsetRenderer, HeadsetSettings};
use tandem_xr::render::{moment_draw_list, DrawList, Moment};
use tandem_xr::script::Script;
use tandem_xr::session::{record_openxr_session, run_script_with};
use tandem_xr::{GrammarSettings, SceneGeometry};

/// The environment is process-wide: one OpenXR test at a time.
static ENV: Mutex<()> = Mutex::new(());

const EYE: [u32; 2] = [256, 192];
/// The first frame rendered: the first one at or after 4.8 s (group 1 relative, group 2
/// absolute), then a few more.
const FROM_NS: u64 = 4_800_000_000;
/// How far the head looks down, radians.
const LOOK_DOWN_RAD: f32 = 0.5;
const FRAMES: usize = 5;

#[test]
fn the_gear_train_is_rendered_into_the_runtime_swapchain() {
    let _guard = ENV.lock().unwrap_or_else(|e| e.into_inner());
    let dir = tempfile::tempdir().unwrap();
    let script = Script::try_load(&repo_root().join("tests/scripts/gear-train.script")).unwrap();
    let geometry = SceneGeometry::try_new(&script.scene).unwrap();
    // the script's frames, as the runtime will report them, and the grammar's view of each
    let (_, mut session) = record_openxr_session(&script, &dir.path().join("rec.mcap")).unwrap();
    let mut moments: Vec<Moment> = Vec::new();
    run_script_with(
        &script,
        &dir.path().join("run.mcap"),
        GrammarSettings::default(),
        |rec, out, state| {
            moments.push(Moment {
                frame: rec.frame,
                output: out.clone(),
                state: state.clone(),
            });
        },
    )
    .unwrap();
    assert_eq!(moments.len(), session.frames.len());
    let first = moments
        .iter()
        .position(|m| m.frame.time_ns >= FROM_NS)
        .unwrap();
    let moments: Vec<Moment> = moments.drain(first..first + FRAMES).collect();
    session.frames = session.frames[first..first + FRAMES].to_vec();
    // the operator looks down at the table (the scripts' head looks level): pitch each head
    // pose down by LOOK_DOWN_RAD about its own x axis
    for f in &mut session.frames {
        let [x, y, z, w] = f.head.orientation;
        let q = glam::Quat::from_xyzw(x, y, z, w) * glam::Quat::from_rotation_x(-LOOK_DOWN_RAD);
        f.head.orientation = q.to_array();
    }
    let file = dir.path().join("session.json");
    session.write(&file).unwrap();
    let capture = dir.path().join("capture");
    std::fs::create_dir_all(&capture).unwrap();
    // SAFETY (edition 2021: safe fn): guarded by ENV; nothing else here reads the environment
    std::env::set_var("XR_RUNTIME_JSON", runtime_manifest(dir.path()));
    std::env::set_var(SESSION_ENV, &file);
    std::env::set_var(CAPTURE_ENV, &capture);
    std::env::set_var(VIEW_SIZE_ENV, format!("{}x{}", EYE[0], EYE[1]));

    let mut headset = HeadsetRenderer::connect(&HeadsetSettings::default()).unwrap();
    eprintln!(
        "runtime: {}, adapter: {}",
        headset.runtime_name(),
        headset.adapter()
    );
    assert_eq!(
        headset.runtime_name(),
        tandem_openxr_test_runtime::RUNTIME_NAME
    );
    assert_eq!(headset.eye_size(), EYE);
    let mut rendered = Vec::new();
    let mut lists: Vec<DrawList> = Vec::new();
    for _ in 0..100 {
        let step = headset
            .frame(|t, _eyes| {
                let k = session
                    .frames
                    .iter()
                    .position(|f| f.display_time_ns == t)
                    .unwrap();
                let list = moment_draw_list(&geometry, &moments[k]);
                lists.push(list.clone());
                list
            })
            .unwrap();
        match step {
            FrameStep::Finished => break,
            FrameStep::Rendered {
                display_time_ns,
                eyes,
            } => rendered.push((display_time_ns, eyes)),
            FrameStep::Idle => {}
            FrameStep::Skipped { display_time_ns } => {
                panic!("frame at {display_time_ns} ns skipped")
            }
        }
    }
    assert_eq!(headset.frames_rendered(), FRAMES as u64);
    drop(headset);

    // what the runtime received: one projection layer of two views per frame, at the
    // predicted display times, with the poses it located and non-empty images
    let frames = read_captured_frames(&capture).unwrap();
    // TANDEM_XR_DUMP=DIR writes frame 0's two submitted views as PNG (to look at them)
    if let Some(d) = std::env::var_os("TANDEM_XR_DUMP") {
        for v in 0..2 {
            let rgba = std::fs::read(capture.join(&frames[0].layers[0][v].file)).unwrap();
            Image {
                width: EYE[0],
                height: EYE[1],
                rgba,
            }
            .write_png(&Path::new(&d).join(format!("view-{v}.png")))
            .unwrap();
        }
    }
    assert_eq!(frames.len(), FRAMES);
    for (k, (f, (t, eyes))) in frames.iter().zip(&rendered).enumerate() {
        assert_eq!(f.frame, k as u64);
        assert_eq!(f.display_time_ns, *t);
        assert_eq!(f.display_time_ns, session.frames[k].display_time_ns);
        assert_eq!(f.layers.len(), 1, "frame {k}");
        let views = &f.layers[0];
        assert_eq!(views.len(), 2);
        let located = eye_poses(&session.frames[k].head);
        for (v, view) in views.iter().enumerate() {
            assert_eq!(
                view.pose, located[v],
                "frame {k} view {v}: the pose submitted is the pose located"
            );
            assert_eq!(view.pose, eyes[v].pose_stage);
            assert_eq!(view.fov, EYE_FOV_RAD);
            assert_eq!(
                view.rect,
                [v as i32 * EYE[0] as i32, 0, EYE[0] as i32, EYE[1] as i32]
            );
            assert!(
                view.non_background > 0.01,
                "frame {k} view {v}: only {:.1}% of the image is not background",
                view.non_background * 100.0
            );
        }
        assert_ne!(
            views[0].checksum, views[1].checksum,
            "frame {k}: both eyes show the same image"
        );
    }
    // three images per swapchain, used in turn
    let indices: Vec<u32> = frames.iter().map(|f| f.layers[0][0].image_index).collect();
    assert_eq!(indices, vec![0, 1, 2, 0, 1]);

    // the offscreen renderer, given the same draw list and the same eyes, draws the same pixels
    let offscreen = StereoRenderer::try_new(EYE[0], EYE[1]).unwrap();
    for k in [0, FRAMES - 1] {
        let eyes = &rendered[k].1;
        let reference = offscreen
            .render_image(&lists[k], &[eyes[0].view, eyes[1].view])
            .unwrap();
        for v in 0..2 {
            let view = &frames[k].layers[0][v];
            let rgba = std::fs::read(capture.join(&view.file)).unwrap();
            let got = Image {
                width: EYE[0],
                height: EYE[1],
                rgba,
            };
            let want = crop(&reference, v as u32 * EYE[0], EYE[0]);
            let (over, mean) = got.difference(&want, 16);
            eprintln!("frame {k} view {v}: {:.3}% of pixels differ by more than 16 levels, mean difference {mean:.3}", over * 100.0);
            assert!(
                over < 0.01 && mean < 1.0,
                "frame {k} view {v}: {:.2}% of pixels differ by more than 16, mean {mean:.2}",
                over * 100.0
            );
            if k == 0 && v == 0 {
                // the relative hull is there: clearly orange pixels
                let orange = got
                    .rgba
                    .chunks_exact(4)
                    .filter(|p| p[0] > p[2].saturating_add(60) && p[1] > p[2])
                    .count();
                assert!(
                    orange > 100,
                    "{orange} orange pixels in the submitted left eye"
                );
                got.write_png(&dir.path().join("left.png")).unwrap();
            }
        }
    }
    common::assert_no_validation_errors(dir.path());
}

#[test]
// FFI: calls the OpenXR API directly (loading the loader, a raw Vulkan create call)
#[allow(unsafe_code)]
fn the_runtime_refuses_a_vulkan_instance_before_the_graphics_requirements() {
    use openxr as xr;
    let _guard = ENV.lock().unwrap_or_else(|e| e.into_inner());
    let dir = tempfile::tempdir().unwrap();
    let script = Script::try_load(&repo_root().join("tests/scripts/gear-train.script")).unwrap();
    let (_, mut session) = record_openxr_session(&script, &dir.path().join("rec.mcap")).unwrap();
    session.frames.truncate(2);
    let file = dir.path().join("session.json");
    session.write(&file).unwrap();
    std::env::set_var("XR_RUNTIME_JSON", runtime_manifest(dir.path()));
    std::env::set_var(SESSION_ENV, &file);
    // SAFETY: loads the system OpenXR loader
    let entry = unsafe { xr::Entry::load(&()) }.unwrap();
    let available = entry.enumerate_extensions().unwrap();
    assert!(available.khr_vulkan_enable2 && available.mnd_headless);
    let mut exts = xr::ExtensionSet::default();
    exts.khr_vulkan_enable2 = true;
    let app = xr::ApplicationInfo {
        application_name: "t",
        application_version: 1,
        engine_name: "t",
        engine_version: 1,
        api_version: xr::Version::new(1, 0, 0),
    };
    let instance = entry.create_instance(&app, &exts, &[], &()).unwrap();
    let system = instance
        .system(xr::FormFactor::HEAD_MOUNTED_DISPLAY)
        .unwrap();
    // SAFETY: the runtime must refuse before it touches the (null) create info or the function
    let r = unsafe {
        unsafe extern "system" fn no_gipa(
            _: xr::sys::platform::VkInstance,
            _: *const std::ffi::c_char,
        ) -> Option<unsafe extern "system" fn()> {
            None
        }
        let info = [0u8; 64];
        instance.create_vulkan_instance(system, no_gipa, info.as_ptr().cast())
    };
    assert_eq!(
        r.err(),
        Some(xr::sys::Result::ERROR_GRAPHICS_REQUIREMENTS_CALL_MISSING)
    );
    // and a headless session is refused when XR_MND_headless was not enabled
    // SAFETY: a headless session has no graphics binding
    let headless = unsafe {
        instance.create_session::<xr::Headless>(system, &xr::headless::SessionCreateInfo {})
    };
    assert_eq!(
        headless.err(),
        Some(xr::sys::Result::ERROR_GRAPHICS_DEVICE_INVALID)
    );
}
