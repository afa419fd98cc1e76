//! The messages. Every one starts with `layout_version`, so that a peer built from another
//! layout is refused when it opens a service (see [`crate::service`]) and never reads garbage.

use iceoryx2::prelude::ZeroCopySend;

/// The version of every layout in this module; bump it when any of them changes.
pub const LAYOUT_VERSION: u64 = 7;
/// The most commands the grammar issues in one frame (two hands, with room to spare).
pub const MAX_COMMANDS_PER_FRAME: usize = 4;
/// The longest object name on the wire, in bytes.
pub const MAX_NAME_BYTES: usize = 64;
/// The longest refusal reason on the wire, in bytes (longer ones are cut at a char boundary).
pub const MAX_REASON_BYTES: usize = 248;

macro_rules! fixed_text {
    ($(#[$m:meta])* $name:ident, $cap:expr, $tn:literal) => {
        $(#[$m])*
        #[derive(Clone, Copy, Debug, PartialEq, Eq, ZeroCopySend)]
        #[type_name($tn)]
        #[repr(C)]
        pub struct $name {
            /// Bytes used.
            pub len: u32,
            /// UTF-8 text, `len` bytes of it valid.
            pub bytes: [u8; $cap],
        }

        impl Default for $name {
            fn default() -> Self {
                Self { len: 0, bytes: [0; $cap] }
            }
        }

        impl $name {
            /// Capacity in bytes.
            pub const CAPACITY: usize = $cap;

            /// Copies `text` in, or `None` if it does not fit.
            pub fn try_new(text: &str) -> Option<Self> {
                let b = text.as_bytes();
                if b.len() > $cap {
                    return None;
                }
                let mut out = Self::default();
                out.bytes[..b.len()].copy_from_slice(b);
                out.len = b.len() as u32;
                Some(out)
            }

            /// Copies `text` in, cut at a char boundary if it is too long.
            pub fn lossy(text: &str) -> Self {
                let mut end = text.len().min($cap);
                while !text.is_char_boundary(end) {
                    end -= 1;
                }
                let mut out = Self::default();
                out.bytes[..end].copy_from_slice(&text.as_bytes()[..end]);
                out.len = end as u32;
                out
            }

            /// The bytes in use (empty if `len` is out of range).
            pub fn as_bytes(&self) -> &[u8] {
                self.bytes.get(..self.len as usize).unwrap_or(&[])
            }

            /// The text, or `None` if it is not valid UTF-8.
            pub fn as_str(&self) -> Option<&str> {
                std::str::from_utf8(self.as_bytes()).ok()
            }
        }
    };
}

fixed_text!(
    /// An object name.
    NameText, MAX_NAME_BYTES, "tandem.NameText.v1"
);
fixed_text!(
    /// A refusal reason in plain words.
    ReasonText, MAX_REASON_BYTES, "tandem.ReasonText.v1"
);
fixed_text!(
    /// A state hash in hex (blake3, 64 characters).
    HashText, 64, "tandem.HashText.v1"
);

/// A pose: metres and a unit quaternion `(x, y, z, w)`, world frame z-up.
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("tandem.PoseWire.v1")]
#[repr(C)]
pub struct PoseWire {
    /// Position in metres.
    pub translation_m: [f64; 3],
    /// Orientation `(x, y, z, w)`.
    pub rotation_xyzw: [f64; 4],
}

/// Button bits of [`HandWire::buttons`].
pub mod button {
    /// A (right) or X (left).
    pub const PRIMARY: u32 = 1;
    /// B (right) or Y (left).
    pub const SECONDARY: u32 = 2;
    /// The thumbstick is pressed in.
    pub const THUMBSTICK_CLICK: u32 = 4;
    /// The menu button.
    pub const MENU: u32 = 8;
    /// Tracking bit: the aim pose is valid.
    pub const TRACK_AIM: u32 = 1;
    /// Tracking bit: the grip pose is valid.
    pub const TRACK_GRIP: u32 = 2;
}

/// One controller at one instant.
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("tandem.HandWire.v1")]
#[repr(C)]
pub struct HandWire {
    /// The aim (pointer) pose.
    pub aim: PoseWire,
    /// The grip pose.
    pub grip: PoseWire,
    /// Trigger value, 0..=1.
    pub trigger: f64,
    /// Squeeze (grip button) value, 0..=1.
    pub squeeze: f64,
    /// Thumbstick x and y, -1..=1.
    pub thumbstick: [f64; 2],
    /// [`button`] bits.
    pub buttons: u32,
    /// Tracking bits ([`button::TRACK_AIM`], [`button::TRACK_GRIP`]).
    pub tracking: u32,
}

/// Both controllers and the head at one instant.
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("tandem.ControllerFrameWire.v1")]
#[repr(C)]
pub struct ControllerFrameWire {
    /// Session time in nanoseconds (script time, or the runtime's display time).
    pub time_ns: u64,
    /// Head pose.
    pub head: PoseWire,
    /// Left controller.
    pub left: HandWire,
    /// Right controller.
    pub right: HandWire,
}

/// Kinds of [`EditCommandWire::kind`].
pub mod command_kind {
    /// Group one or two objects.
    pub const CREATE_GROUP: u32 = 1;
    /// Add an object to a group.
    pub const ADD_OBJECT: u32 = 2;
    /// Nest a child group into a parent.
    pub const NEST: u32 = 3;
    /// Wrap two groups into a new parent.
    pub const WRAP: u32 = 4;
    /// Delete a group.
    pub const DELETE_GROUP: u32 = 5;
    /// Toggle a group's mode.
    pub const TOGGLE_MODE: u32 = 6;
    /// Set an object's pose.
    pub const SET_OBJECT_POSE: u32 = 7;
    /// Move a group.
    pub const SET_GROUP_POSE: u32 = 8;
    /// Export.
    pub const EXPORT: u32 = 9;
    /// Undo.
    pub const UNDO: u32 = 10;
    /// Redo.
    pub const REDO: u32 = 11;
}

/// An edit command from the interaction grammar (a `tandem_journal::Command` on the wire).
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("tandem.EditCommandWire.v1")]
#[repr(C)]
pub struct EditCommandWire {
    /// One of [`command_kind`].
    pub kind: u32,
    /// The first group operand (group, parent or first).
    pub group_a: u32,
    /// The second group operand (child or second).
    pub group_b: u32,
    /// Objects used in `objects`.
    pub object_count: u32,
    /// Object operands.
    pub objects: [NameText; 2],
    /// The pose operand.
    pub pose: PoseWire,
}

/// Kinds of [`FrameMsg::kind`].
pub mod frame_kind {
    /// A controller frame and the commands the grammar issued for it.
    pub const FRAME: u32 = 1;
    /// The script is over: finish the journal.
    pub const END: u32 = 2;
}

/// xr → hierarchy: one controller frame and the commands the grammar issued for it (in order).
/// Frames are numbered from 1 within a session. The frame crosses once, in binary: the
/// hierarchy writes its journal record from it ([`crate::convert::frame_record`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("tandem.FrameMsg.v1")]
#[repr(C)]
pub struct FrameMsg {
    /// [`LAYOUT_VERSION`].
    pub layout_version: u64,
    /// One of [`frame_kind`].
    pub kind: u32,
    /// Commands used in `commands`.
    pub command_count: u32,
    /// 1 for the first frame of the session, then consecutive.
    pub frame_index: u64,
    /// The state version the frame was interpreted against.
    pub state_seq: u64,
    /// The CPU the sender ran on as it sent, plus one (0: unknown); see
    /// [`crate::runtime::current_cpu`].
    pub sender_cpu: u32,
    /// Padding (zero).
    pub reserved: u32,
    /// The frame.
    pub frame: ControllerFrameWire,
    /// The commands.
    pub commands: [EditCommandWire; MAX_COMMANDS_PER_FRAME],
}

/// The outcome of one command.
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("tandem.CommandResultWire.v1")]
#[repr(C)]
pub struct CommandResultWire {
    /// 1 if accepted (the event is on disk), 0 if rejected.
    pub accepted: u32,
    /// Padding (zero).
    pub reserved: u32,
    /// The event's seq when accepted.
    pub seq: u64,
    /// Why it was rejected (empty when accepted).
    pub reason: ReasonText,
}

/// hierarchy → xr: the acknowledgement of one [`FrameMsg`].
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("tandem.EditAckMsg.v1")]
#[repr(C)]
pub struct EditAckMsg {
    /// [`LAYOUT_VERSION`].
    pub layout_version: u64,
    /// The hierarchy instance that answered (its process id).
    pub epoch: u64,
    /// The frame answered.
    pub frame_index: u64,
    /// The state version after the frame's commands.
    pub state_seq: u64,
    /// The state hash after the frame's commands.
    pub state_hash: HashText,
    /// Results used in `results`.
    pub result_count: u32,
    /// 1 if this acknowledges [`frame_kind::END`] (the journal is finished).
    pub finished: u32,
    /// The CPU the hierarchy ran on as it sent this, plus one (0: unknown); see
    /// [`crate::runtime::current_cpu`].
    pub sender_cpu: u32,
    /// Padding (zero).
    pub reserved: u32,
    /// One result per command, in order.
    pub results: [CommandResultWire; MAX_COMMANDS_PER_FRAME],
}

/// hierarchy → all: the header of the hierarchy state; the payload is the state as a slice of
/// [`StateItem`]s ([`crate::statewire`]). Published after every change, kept as history for
/// late joiners.
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("tandem.StateHeader.v1")]
#[repr(C)]
pub struct StateHeader {
    /// [`LAYOUT_VERSION`].
    pub layout_version: u64,
    /// The hierarchy instance (its process id).
    pub epoch: u64,
    /// Events applied.
    pub seq: u64,
    /// Frames in the journal (the next frame the hierarchy expects is this + 1).
    pub frames_journaled: u64,
    /// 1 once the journal is finished.
    pub finished: u32,
    /// 1 once the hierarchy is exported.
    pub exported: u32,
    /// The state hash.
    pub state_hash: HashText,
}

/// Kinds of [`StateItem::kind`]. A state's payload is, in this order: one `STATE`; one
/// `OBJECT` per scene object, in scene order; per group, ascending by id, a `GROUP` followed
/// by its `MEMBER`s and `CHILD`ren; then per undo step, oldest first, an `UNDO` followed by
/// its patch; then per redo step, the next redo last, a `REDO` followed by its patch. A patch
/// is `OBJECT`s (the objects it sets, in its order), then `GROUP`s (each with its members and
/// children) and `GROUP_REMOVED`s in its order.
pub mod state_item {
    /// The whole state: `a` = the id the next new group gets, `b` = 1 once exported.
    pub const STATE: u32 = 1;
    /// An object: `a` = its index in the scene, `b` = its group's id + 1 (0: ungrouped),
    /// `pose` = its pose in the world.
    pub const OBJECT: u32 = 2;
    /// A group: `a` = its id, `b` = its parent's id + 1 (0: a root), `c` = its mode
    /// (0 relative, 1 absolute), `pose` = its frame in the world.
    pub const GROUP: u32 = 3;
    /// A member of the group before: `a` = the object's index.
    pub const MEMBER: u32 = 4;
    /// A child of the group before: `a` = the child group's id.
    pub const CHILD: u32 = 5;
    /// An undo step: `a` and `b` as in `STATE`, for the state the step restores.
    pub const UNDO: u32 = 6;
    /// A redo step: `a` and `b` as in `STATE`, for the state the step restores.
    pub const REDO: u32 = 7;
    /// In a patch: the group `a` is removed.
    pub const GROUP_REMOVED: u32 = 8;
}

/// One element of a state's payload (see [`state_item`]): fixed-layout, read in place.
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("tandem.StateItem.v1")]
#[repr(C)]
pub struct StateItem {
    /// One of [`state_item`].
    pub kind: u32,
    /// See [`state_item`].
    pub a: u32,
    /// See [`state_item`].
    pub b: u32,
    /// See [`state_item`].
    pub c: u32,
    /// See [`state_item`].
    pub pose: PoseWire,
}

/// hierarchy → all: the header of one journal event (payload: the event's JSON, as in the
/// journal's edit channel).
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("tandem.EventHeader.v1")]
#[repr(C)]
pub struct EventHeader {
    /// [`LAYOUT_VERSION`].
    pub layout_version: u64,
    /// The hierarchy instance (its process id).
    pub epoch: u64,
    /// The event's seq (1 for the session's first accepted edit, then consecutive).
    pub seq: u64,
    /// The frame whose command it was.
    pub frame_index: u64,
}

/// viz → supervisor: what the live recording holds so far; published on every status tick
/// and once more, with `closed` = 1, after the recording is flushed and closed.
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("tandem.VizStatusMsg.v1")]
#[repr(C)]
pub struct VizStatusMsg {
    /// [`LAYOUT_VERSION`].
    pub layout_version: u64,
    /// Hierarchy states logged (with their hulls).
    pub states_logged: u64,
    /// Journal events logged.
    pub events_logged: u64,
    /// Journal events that never arrived (a gap in their seqs).
    pub events_missed: u64,
    /// Rejections logged.
    pub rejections_logged: u64,
    /// Controller frames received.
    pub frames_received: u64,
    /// Controller frames logged (the latest of each wake-up).
    pub frames_logged: u64,
    /// Plans (or planning failures) logged.
    pub plans_logged: u64,
    /// Simulator states logged.
    pub sim_states_logged: u64,
    /// Simulator states of a run that never arrived (gaps in `state_index`).
    pub sim_states_missed: u64,
    /// 1 once the recording is flushed and closed (the process is stopping).
    pub closed: u32,
    /// 1 if the final flush failed.
    pub flush_failed: u32,
}

/// bridge → this host's processes: the link to the other host of a two-host session
/// (docs/bridge.md), published by tandem-bridge when it starts, on every change and once a
/// second. It never crosses the link. No publisher: a session on one host.
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("tandem.LinkStatusMsg.v1")]
#[repr(C)]
pub struct LinkStatusMsg {
    /// [`LAYOUT_VERSION`].
    pub layout_version: u64,
    /// 1 while the other host's bridge is connected.
    pub up: u32,
    /// The other host: [`LinkStatusMsg::PEER_XR`] or [`LinkStatusMsg::PEER_ROBOT`].
    pub peer: u32,
    /// How many times the link went down so far.
    pub downs: u64,
    /// How long the link has been in its present state (milliseconds).
    pub for_ms: u64,
}

impl LinkStatusMsg {
    /// The other host is the xr host.
    pub const PEER_XR: u32 = 0;
    /// The other host is the robot host.
    pub const PEER_ROBOT: u32 = 1;

    /// `xr` or `robot`: the other host.
    pub fn peer_name(&self) -> &'static str {
        if self.peer == Self::PEER_ROBOT {
            "robot"
        } else {
            "xr"
        }
    }
}

/// hierarchy → all: the header of the scene (payload: the scene's canonical JSON).
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("tandem.SceneHeader.v1")]
#[repr(C)]
pub struct SceneHeader {
    /// [`LAYOUT_VERSION`].
    pub layout_version: u64,
    /// The hierarchy instance.
    pub epoch: u64,
}

/// Kinds of [`HullItem::kind`].
pub mod hull_item {
    /// A group header: `group`, `a` = vertex count, `b` = triangle count, `c` = mode
    /// (0 relative, 1 absolute), `version` = the group hull's version (it increases by one
    /// whenever that group's hull is recomputed); the vertices and then the triangles follow.
    pub const GROUP: u32 = 1;
    /// A vertex at `position_m`.
    pub const VERTEX: u32 = 2;
    /// A triangle `a, b, c` (indices into the group's vertices, counter-clockwise from outside).
    pub const TRIANGLE: u32 = 3;
}

/// One element of a hull set's payload.
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("tandem.HullItem.v2")]
#[repr(C)]
pub struct HullItem {
    /// One of [`hull_item`].
    pub kind: u32,
    /// The group (group headers).
    pub group: u32,
    /// See [`hull_item`].
    pub a: u32,
    /// See [`hull_item`].
    pub b: u32,
    /// See [`hull_item`].
    pub c: u32,
    /// Padding (zero).
    pub reserved: u32,
    /// The group hull's version (group headers).
    pub version: u64,
    /// A vertex position in metres (vertices).
    pub position_m: [f64; 3],
}

/// hull → all: the header of a hull set; the payload is a slice of [`HullItem`]s.
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("tandem.HullSetHeader.v2")]
#[repr(C)]
pub struct HullSetHeader {
    /// [`LAYOUT_VERSION`].
    pub layout_version: u64,
    /// The state version the hulls were computed from.
    pub state_seq: u64,
    /// Groups in the set.
    pub group_count: u32,
    /// Groups recomputed for this state (the rest came from the cache).
    pub recomputed_count: u32,
    /// The state hash the hulls were computed from.
    pub state_hash: HashText,
}

/// hierarchy → planner: the header of an assembly spec (payload: the exported state as JSON,
/// with the scene; see `tandem_journal`'s export).
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("tandem.AssemblySpecHeader.v1")]
#[repr(C)]
pub struct AssemblySpecHeader {
    /// [`LAYOUT_VERSION`].
    pub layout_version: u64,
    /// The seq of the export event.
    pub seq: u64,
    /// The state hash at export.
    pub state_hash: HashText,
}

/// sim → planner: the header of the settled targets of an assembly spec (payload: JSON
/// [`crate::spec::TargetsPayload`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("tandem.TargetsHeader.v1")]
#[repr(C)]
pub struct TargetsHeader {
    /// [`LAYOUT_VERSION`].
    pub layout_version: u64,
    /// The seq of the export the targets are for.
    pub spec_seq: u64,
    /// 1 if settling succeeded; 0 if the payload is the reason it failed.
    pub ok: u32,
    /// Padding (zero).
    pub reserved: u32,
}

/// planner → sim, viz: the header of a plan (payload: the plan as JSON).
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("tandem.PlanHeader.v1")]
#[repr(C)]
pub struct PlanHeader {
    /// [`LAYOUT_VERSION`].
    pub layout_version: u64,
    /// The seq of the export the plan is for.
    pub spec_seq: u64,
    /// 1 if planning succeeded; 0 if the payload is the reason it failed.
    pub ok: u32,
    /// Padding (zero).
    pub reserved: u32,
}

/// The UR5's joints on the wire.
pub const SIM_JOINTS: usize = 6;

/// One object's simulated pose (an element of a sim state's payload).
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("tandem.ObjectPoseWire.v1")]
#[repr(C)]
pub struct ObjectPoseWire {
    /// The object's index in the scene.
    pub object: u32,
    /// Padding (zero).
    pub reserved: u32,
    /// Its world pose.
    pub pose: PoseWire,
}

/// sim → viz, supervisor: one simulation state (published at the sim's state rate, in
/// simulated time); the payload is every object's pose ([`ObjectPoseWire`]s, scene order).
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("tandem.SimStateHeader.v2")]
#[repr(C)]
pub struct SimStateHeader {
    /// [`LAYOUT_VERSION`].
    pub layout_version: u64,
    /// The seq of the export simulated.
    pub spec_seq: u64,
    /// Simulated time in nanoseconds since the plan started.
    pub sim_time_ns: u64,
    /// Joint positions in radians.
    pub joint_positions_rad: [f64; SIM_JOINTS],
    /// Joint velocities in radians per second.
    pub joint_velocities_rad_per_s: [f64; SIM_JOINTS],
    /// Index of the plan segment under way.
    pub segment: u32,
    /// 1 on the last state of the run.
    pub done: u32,
    /// Index of this state in its run (0, 1, 2, …; the final `done` state repeats the last
    /// index), so that a subscriber can count states it missed.
    pub state_index: u64,
}

/// sim → all: the header of the simulation report (payload: JSON, the sim's report or the
/// reason the plan could not be executed).
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("tandem.SimReportHeader.v1")]
#[repr(C)]
pub struct SimReportHeader {
    /// [`LAYOUT_VERSION`].
    pub layout_version: u64,
    /// The seq of the export simulated.
    pub spec_seq: u64,
    /// 1 if the payload is a report; 0 if it is the reason the run failed.
    pub ok: u32,
    /// 1 if the report says the assembly succeeded.
    pub success: u32,
}

/// xr → hierarchy: the header of a session (payload: JSON [`crate::SessionSpec`]): the scene
/// and the journal settings of the session the frames belong to.
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("tandem.SessionHeader.v1")]
#[repr(C)]
pub struct SessionHeader {
    /// [`LAYOUT_VERSION`].
    pub layout_version: u64,
}
