//! Property: random frame streams never panic, every command is either accepted or refused
//! with a reason, the hierarchy stays consistent, and the same stream gives the same commands.
#![allow(clippy::unwrap_used)]

use glam::{DQuat, DVec3};
use proptest::prelude::*;
use tandem_journal::{check_invariants, Command, Pose, Scene, State};
use tandem_xr::grammar::{Grammar, GrammarSettings};
use tandem_xr::{ControllerFrame, HandFrame, SceneGeometry};

#[derive(Clone, Debug)]
struct HandSpec {
    position: [f64; 3],
    target: u8,
    noise: [f64; 3],
    trigger: u8,
    squeeze: u8,
    buttons: u8,
    stick: i8,
    tracked: bool,
}

fn hand_spec() -> impl Strategy<Value = HandSpec> {
    (
        [0.2f64..0.7, -0.7f64..0.4, -0.02f64..0.3],
        any::<u8>(),
        [-0.02f64..0.02, -0.02f64..0.02, -0.02f64..0.02],
        0u8..7,
        0u8..7,
        any::<u8>(),
        -2i8..=2,
        prop::bool::weighted(0.97),
    )
        .prop_map(|(position, target, noise, trigger, squeeze, buttons, stick, tracked)| HandSpec {
            position,
            target,
            noise,
            trigger,
            squeeze,
            buttons,
            stick,
            tracked,
        })
}

fn level(k: u8) -> f64 {
    [0.0, 0.2, 0.31, 0.5, 0.71, 1.0, f64::NAN][k as usize % 7]
}

fn hand_frame(spec: &HandSpec, state: &State) -> HandFrame {
    let p = DVec3::from_array(spec.position);
    let objs = state.objects();
    let target = objs[spec.target as usize % objs.len()].pose.translation + DVec3::from_array(spec.noise);
    let dir = (target - p).normalize_or(DVec3::NEG_Z);
    let pose = Pose::new(p, DQuat::from_rotation_arc(DVec3::NEG_Z, dir));
    let mut h = HandFrame {
        aim: pose,
        grip: pose,
        trigger: level(spec.trigger),
        squeeze: level(spec.squeeze),
        ..HandFrame::default()
    };
    // buttons are rare: only when the high bits say so
    h.buttons.primary = spec.buttons & 0b1110_0000 == 0b1110_0000;
    h.buttons.secondary = spec.buttons & 0b1101_0000 == 0b1101_0000;
    h.buttons.menu = spec.buttons & 0b0000_0011 == 0b0000_0011;
    h.thumbstick = [f64::from(spec.stick) * 0.5, 0.0];
    h.tracking.aim = spec.tracked;
    h.tracking.grip = spec.tracked;
    h
}

fn run(scene: &Scene, specs: &[(HandSpec, HandSpec, u8)]) -> Vec<(Command, Result<(), String>)> {
    let geometry = SceneGeometry::try_new(scene).unwrap();
    let mut grammar = Grammar::new(geometry, GrammarSettings::default());
    let mut state = State::new(scene);
    let mut log = Vec::new();
    let mut t = 0u64;
    for (l, r, dt) in specs {
        t += 1_000_000 + u64::from(*dt) * 10_000_000;
        let frame = ControllerFrame {
            time_ns: t,
            head: Pose::from_translation(DVec3::new(0.45, -0.8, 0.45)),
            left: hand_frame(l, &state),
            right: hand_frame(r, &state),
        };
        let out = grammar.step(&frame, &state);
        // what is drawn refers to the state the frame was interpreted against
        assert!(out.visible_hulls.windows(2).all(|w| w[0] < w[1]));
        assert!(out.visible_hulls.iter().all(|g| state.group(*g).is_some()));
        for issued in &out.commands {
            match state.try_command(&issued.command) {
                Ok((_, next)) => {
                    check_invariants(&next).unwrap();
                    state = next;
                    grammar.report(issued, Ok(()));
                    log.push((issued.command.clone(), Ok(())));
                }
                Err(reason) => {
                    let msg = reason.to_string();
                    assert!(!msg.trim().is_empty(), "a refusal without a reason: {reason:?}");
                    grammar.report(issued, Err(&reason));
                    log.push((issued.command.clone(), Err(msg)));
                }
            }
        }
    }
    log
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    #[test]
    fn random_frame_streams_never_panic_and_every_command_is_answered(
        specs in prop::collection::vec((hand_spec(), hand_spec(), 0u8..4), 1..160),
        which in 0usize..3,
    ) {
        let name = ["gear-train", "plates-and-screw", "fixture"][which];
        let scene = tandem_journal::scene::load_bundled_scene(name).unwrap();
        let a = run(&scene, &specs);
        let b = run(&scene, &specs);
        prop_assert_eq!(a, b);
    }
}
