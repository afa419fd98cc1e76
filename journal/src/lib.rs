//! Tandem's domain core: the scene model, the hierarchy of constraint groups, edit events and
//! the pure reducer that folds them, the state hash, and the MCAP journal that records them.
//!
//! The journal is the source of truth: the hierarchy is `fold(apply, State::new(scene), events)`.

pub mod event;
pub mod fault;
pub mod frame;
pub mod aabb;
pub mod geometry;
pub mod hash;
pub mod hierarchy;
pub mod view;
pub mod human;
pub mod invariants;
pub mod pose;
pub mod reducer;
pub mod scene;

pub use event::{Command, Edit, EditEvent};
pub use aabb::Aabb;
pub use frame::{Buttons, ControllerFrame, FrameError, FrameRecord, Hand, HandFrame, Tracking, FRAME_RECORD_SCHEMA};
pub use geometry::{Geometry, MeshLoadError, TriMesh};
pub use hierarchy::{Group, GroupId, Mode, ObjectState, State};
pub use view::{GroupView, HierarchyView, ObjectView};
pub use invariants::check_invariants;
pub use pose::Pose;
pub use reducer::{apply, Rejection};
pub use scene::{Scene, SceneObject, TessellateError};
pub mod journal;
pub use journal::{Journal, JournalError, JournalOptions, JournalWriter};
