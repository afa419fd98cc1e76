//! Tandem's xr process as a pure library: the controller frame, selection and hull
//! visibility, the bimanual interaction grammar (the paper's section 3.1), scripted sessions
//! and the replay check of recorded frames. No headset is needed to build or test it.

pub mod geometry;
pub mod grammar;
pub mod hulls;
pub mod link;
pub mod lockstep;
#[cfg(feature = "device")]
pub mod openxr_input;
pub mod render;
pub mod openxr_space;
pub mod replay;
pub mod script;
mod select;
pub mod session;
pub mod source;

// the controller frame is the journal's (its frame channel records it); re-exported for the grammar's users
pub use tandem_journal::frame::{Buttons, ControllerFrame, FrameRecord, Hand, HandFrame, Tracking, AIM_FORWARD, FRAME_RECORD_SCHEMA};
pub use geometry::{Ray, SceneGeometry};
pub use grammar::{FrameOutput, Grammar, GrammarSettings, IssuedCommand, Rule};
