//! The session file the test runtime plays: its format is the crate `tandem_session_file`
//! (xr writes it without depending on this runtime); re-exported here under its old path.

pub use tandem_session_file::*;
