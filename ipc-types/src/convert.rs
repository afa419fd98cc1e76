//! Conversions between the domain's values (edit commands, controller frames, poses) and their
//! wire form.

use glam::{DQuat, DVec3};
use tandem_journal::{Buttons, Command, ControllerFrame, FrameRecord, GroupId, HandFrame, Pose, Tracking};

use crate::wire::{
    button as b, command_kind as k, ControllerFrameWire, EditAckMsg, EditCommandWire, FrameMsg, HandWire, NameText, ObjectPoseWire,
    PoseWire, MAX_COMMANDS_PER_FRAME,
};

/// Why a value could not be put on or taken off the wire.
#[derive(Debug, thiserror::Error)]
pub enum ConvertError {
    /// An object name is longer than the wire allows.
    #[error("object name {0:?} is longer than {max} bytes", max = NameText::CAPACITY)]
    NameTooLong(String),
    /// A command has more objects than the wire carries.
    #[error("a command with {0} objects does not fit the wire (at most 2)")]
    TooManyObjects(usize),
    /// The kind is unknown (a peer built from another layout).
    #[error("unknown command kind {0}")]
    UnknownKind(u32),
    /// Text on the wire is not UTF-8.
    #[error("an object name on the wire is not UTF-8")]
    BadText,
    /// A frame says it carries more commands than the wire holds.
    #[error("{0} commands in one frame (at most {MAX_COMMANDS_PER_FRAME})")]
    TooManyCommands(usize),
}

/// The edit commands a frame message carries, decoded.
pub fn frame_commands(msg: &FrameMsg) -> Result<Vec<Command>, ConvertError> {
    let n = msg.command_count as usize;
    if n > MAX_COMMANDS_PER_FRAME {
        return Err(ConvertError::TooManyCommands(n));
    }
    msg.commands[..n].iter().map(command_from_wire).collect()
}

/// The journal record of a frame message: its controller frame and the state seq the grammar
/// interpreted it against. The frame crosses the wire once, in binary; the hierarchy writes
/// this record, the same bytes that `tandem run` writes for the frame.
pub fn frame_record(msg: &FrameMsg) -> FrameRecord {
    FrameRecord { state_seq: msg.state_seq, frame: frame_from_wire(&msg.frame) }
}

/// A controller frame on the wire.
pub fn frame_to_wire(f: &ControllerFrame) -> ControllerFrameWire {
    ControllerFrameWire { time_ns: f.time_ns, head: pose_to_wire(&f.head), left: hand_to_wire(&f.left), right: hand_to_wire(&f.right) }
}

/// A controller frame off the wire (button and tracking bits it does not know are ignored).
pub fn frame_from_wire(w: &ControllerFrameWire) -> ControllerFrame {
    ControllerFrame { time_ns: w.time_ns, head: pose_from_wire(&w.head), left: hand_from_wire(&w.left), right: hand_from_wire(&w.right) }
}

fn hand_to_wire(h: &HandFrame) -> HandWire {
    let bit = |on: bool, bit: u32| u32::from(on) * bit;
    let buttons = bit(h.buttons.primary, b::PRIMARY)
        | bit(h.buttons.secondary, b::SECONDARY)
        | bit(h.buttons.thumbstick_click, b::THUMBSTICK_CLICK)
        | bit(h.buttons.menu, b::MENU);
    let tracking = bit(h.tracking.aim, b::TRACK_AIM) | bit(h.tracking.grip, b::TRACK_GRIP);
    HandWire { aim: pose_to_wire(&h.aim), grip: pose_to_wire(&h.grip), trigger: h.trigger, squeeze: h.squeeze, thumbstick: h.thumbstick, buttons, tracking }
}

fn hand_from_wire(w: &HandWire) -> HandFrame {
    let on = |bits: u32, bit: u32| bits & bit != 0;
    HandFrame {
        aim: pose_from_wire(&w.aim),
        grip: pose_from_wire(&w.grip),
        trigger: w.trigger,
        squeeze: w.squeeze,
        buttons: Buttons {
            primary: on(w.buttons, b::PRIMARY),
            secondary: on(w.buttons, b::SECONDARY),
            thumbstick_click: on(w.buttons, b::THUMBSTICK_CLICK),
            menu: on(w.buttons, b::MENU),
        },
        thumbstick: w.thumbstick,
        tracking: Tracking { aim: on(w.tracking, b::TRACK_AIM), grip: on(w.tracking, b::TRACK_GRIP) },
    }
}

/// An acknowledgement's results, one per command of its frame: the accepted command's event
/// seq, or why it was refused.
pub fn ack_results(ack: &EditAckMsg) -> Vec<Result<u64, String>> {
    let n = (ack.result_count as usize).min(MAX_COMMANDS_PER_FRAME);
    ack.results[..n]
        .iter()
        .map(|r| if r.accepted == 1 { Ok(r.seq) } else { Err(r.reason.as_str().unwrap_or("(reason not readable)").to_string()) })
        .collect()
}

/// The object poses of a simulator state, by object index.
pub fn object_poses(items: &[ObjectPoseWire]) -> Vec<(u32, Pose)> {
    items.iter().map(|o| (o.object, pose_from_wire(&o.pose))).collect()
}

/// A pose on the wire.
pub fn pose_to_wire(p: &Pose) -> PoseWire {
    PoseWire {
        translation_m: p.translation.to_array(),
        rotation_xyzw: [p.rotation.x, p.rotation.y, p.rotation.z, p.rotation.w],
    }
}

/// A pose off the wire.
pub fn pose_from_wire(p: &PoseWire) -> Pose {
    let [x, y, z, w] = p.rotation_xyzw;
    Pose { translation: DVec3::from_array(p.translation_m), rotation: DQuat::from_xyzw(x, y, z, w) }
}

fn name(s: &str) -> Result<NameText, ConvertError> {
    NameText::try_new(s).ok_or_else(|| ConvertError::NameTooLong(s.to_string()))
}

fn one_object(kind: u32, object: &str) -> Result<EditCommandWire, ConvertError> {
    let mut w = EditCommandWire { kind, object_count: 1, ..EditCommandWire::default() };
    w.objects[0] = name(object)?;
    Ok(w)
}

/// Puts a command on the wire.
pub fn command_to_wire(c: &Command) -> Result<EditCommandWire, ConvertError> {
    let plain = |kind| EditCommandWire { kind, ..EditCommandWire::default() };
    let groups = |kind, a: GroupId, b: GroupId| EditCommandWire { kind, group_a: a.0, group_b: b.0, ..EditCommandWire::default() };
    Ok(match c {
        Command::CreateGroup { objects } => {
            if objects.is_empty() || objects.len() > 2 {
                return Err(ConvertError::TooManyObjects(objects.len()));
            }
            let mut w = plain(k::CREATE_GROUP);
            for (i, o) in objects.iter().enumerate() {
                w.objects[i] = name(o)?;
            }
            w.object_count = objects.len() as u32;
            w
        }
        Command::AddObject { group, object } => {
            let mut w = one_object(k::ADD_OBJECT, object)?;
            w.group_a = group.0;
            w
        }
        Command::Nest { parent, child } => groups(k::NEST, *parent, *child),
        Command::Wrap { first, second } => groups(k::WRAP, *first, *second),
        Command::DeleteGroup { group } => groups(k::DELETE_GROUP, *group, GroupId(0)),
        Command::ToggleMode { group } => groups(k::TOGGLE_MODE, *group, GroupId(0)),
        Command::SetObjectPose { object, pose } => {
            let mut w = one_object(k::SET_OBJECT_POSE, object)?;
            w.pose = pose_to_wire(pose);
            w
        }
        Command::SetGroupPose { group, pose } => {
            let mut w = groups(k::SET_GROUP_POSE, *group, GroupId(0));
            w.pose = pose_to_wire(pose);
            w
        }
        Command::Export => plain(k::EXPORT),
        Command::Undo => plain(k::UNDO),
        Command::Redo => plain(k::REDO),
    })
}

/// Takes a command off the wire.
pub fn command_from_wire(w: &EditCommandWire) -> Result<Command, ConvertError> {
    let object = |i: usize| -> Result<String, ConvertError> {
        w.objects.get(i).and_then(|t| t.as_str()).map(str::to_string).ok_or(ConvertError::BadText)
    };
    let (a, b) = (GroupId(w.group_a), GroupId(w.group_b));
    Ok(match w.kind {
        k::CREATE_GROUP => {
            let n = w.object_count as usize;
            if n == 0 || n > 2 {
                return Err(ConvertError::TooManyObjects(n));
            }
            Command::CreateGroup { objects: (0..n).map(object).collect::<Result<_, _>>()? }
        }
        k::ADD_OBJECT => Command::AddObject { group: a, object: object(0)? },
        k::NEST => Command::Nest { parent: a, child: b },
        k::WRAP => Command::Wrap { first: a, second: b },
        k::DELETE_GROUP => Command::DeleteGroup { group: a },
        k::TOGGLE_MODE => Command::ToggleMode { group: a },
        k::SET_OBJECT_POSE => Command::SetObjectPose { object: object(0)?, pose: pose_from_wire(&w.pose) },
        k::SET_GROUP_POSE => Command::SetGroupPose { group: a, pose: pose_from_wire(&w.pose) },
        k::EXPORT => Command::Export,
        k::UNDO => Command::Undo,
        k::REDO => Command::Redo,
        other => return Err(ConvertError::UnknownKind(other)),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wire::{CommandResultWire, ReasonText};

    #[test]
    fn a_frame_decodes_its_commands_and_refuses_a_count_past_the_wire() {
        let mut msg = FrameMsg { command_count: 2, ..FrameMsg::default() };
        msg.commands[0] = command_to_wire(&Command::Undo).expect("to the wire");
        msg.commands[1] = command_to_wire(&Command::Export).expect("to the wire");
        assert_eq!(frame_commands(&msg).expect("decodes"), vec![Command::Undo, Command::Export]);
        msg.command_count = MAX_COMMANDS_PER_FRAME as u32 + 1;
        assert!(matches!(frame_commands(&msg), Err(ConvertError::TooManyCommands(5))));
    }

    #[test]
    fn an_ack_decodes_one_result_per_command() {
        let mut ack = EditAckMsg { result_count: 2, ..EditAckMsg::default() };
        ack.results[0] = CommandResultWire { accepted: 1, seq: 7, ..CommandResultWire::default() };
        ack.results[1] = CommandResultWire { accepted: 0, reason: ReasonText::lossy("no group"), ..CommandResultWire::default() };
        assert_eq!(ack_results(&ack), vec![Ok(7), Err("no group".to_string())]);
    }

    #[test]
    fn a_frame_crosses_the_wire_exactly_and_records_the_bytes_its_sender_would() {
        let pose = |x: f64, a: f64| Pose { translation: DVec3::new(x, -0.0, 1.0 / 3.0), rotation: DQuat::from_rotation_y(a) };
        let mut frame = ControllerFrame { time_ns: 11_111_111_111, head: pose(0.1, 0.3), ..ControllerFrame::default() };
        frame.left = HandFrame {
            aim: pose(0.2, -1.1),
            grip: pose(0.25, 2.0),
            trigger: 0.75,
            squeeze: 1.0,
            buttons: Buttons { primary: true, secondary: false, thumbstick_click: true, menu: false },
            thumbstick: [-0.5, 1e-17],
            tracking: Tracking { aim: true, grip: false },
        };
        frame.right.buttons = Buttons { primary: false, secondary: true, thumbstick_click: false, menu: true };
        frame.right.tracking = Tracking { aim: false, grip: true };
        let msg = FrameMsg { state_seq: 42, frame: frame_to_wire(&frame), ..FrameMsg::default() };
        let record = frame_record(&msg);
        assert_eq!(record, FrameRecord { state_seq: 42, frame });
        let sent = FrameRecord { state_seq: 42, frame }.try_to_json().expect("records");
        assert_eq!(record.try_to_json().expect("records"), sent);
    }

    #[test]
    fn every_command_round_trips() {
        let pose = Pose { translation: DVec3::new(0.1, -0.2, 0.3), rotation: DQuat::from_rotation_z(0.7) };
        let all = vec![
            Command::CreateGroup { objects: vec!["gear_a".into()] },
            Command::CreateGroup { objects: vec!["gear_a".into(), "shaft_in".into()] },
            Command::AddObject { group: GroupId(3), object: "gear_c".into() },
            Command::Nest { parent: GroupId(1), child: GroupId(2) },
            Command::Wrap { first: GroupId(4), second: GroupId(5) },
            Command::DeleteGroup { group: GroupId(7) },
            Command::ToggleMode { group: GroupId(2) },
            Command::SetObjectPose { object: "plate".into(), pose },
            Command::SetGroupPose { group: GroupId(9), pose },
            Command::Export,
            Command::Undo,
            Command::Redo,
        ];
        for c in all {
            let w = command_to_wire(&c).map_err(|e| e.to_string());
            assert_eq!(w.as_ref().map(|w| command_from_wire(w).map_err(|e| e.to_string())), Ok(Ok(c)));
        }
    }

    #[test]
    fn a_long_name_is_refused_not_cut() {
        let c = Command::CreateGroup { objects: vec!["x".repeat(65)] };
        assert!(matches!(command_to_wire(&c), Err(ConvertError::NameTooLong(_))));
    }

    #[test]
    fn an_unknown_kind_is_an_error() {
        let w = EditCommandWire { kind: 99, ..EditCommandWire::default() };
        assert!(matches!(command_from_wire(&w), Err(ConvertError::UnknownKind(99))));
    }
}
