//! Tandem's wire types: the `#[repr(C)]` messages that the processes exchange over iceoryx2
//! shared memory, the service names (under a configurable prefix, `tandem` by default) and the
//! layout version that every service records and every peer checks when it connects.
//!
//! Fixed-size messages (controller frames, edit commands, acknowledgements) are plain
//! `#[repr(C)]` structs. Messages whose size depends on the scene (hierarchy state, scene,
//! assembly spec, plan, sim state) are a `#[repr(C)]` header followed by a dynamically sized
//! slice; the hull set is a header followed by a slice of [`HullItem`]s (a per-group header
//! item, then that group's vertices and triangles).

pub mod convert;
pub mod hullset;
pub mod node;
pub mod port;
pub mod runtime;
pub mod service;
pub mod shell;
pub mod spec;
pub mod statewire;
pub mod wire;

pub use convert::{command_from_wire, command_to_wire, frame_from_wire, frame_record, frame_to_wire, ConvertError};
pub use service::{layout_attributes, layout_verifier, IpcError, Services, Topic, LAYOUT_ATTRIBUTE};
pub use wire::*;
pub use port::{Ipc, SessionSpec};
