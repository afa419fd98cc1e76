//! The subcommands of `tandem`.

pub mod exit;
pub mod hull;
pub mod inspect;
pub mod journal;
pub mod plan;
pub mod progress;
pub mod roles;
pub mod replay;
pub mod render;
pub mod run;
pub mod xr_session;
// issue 5: the supervisor, `tandem up`, `tandem demo`, the runtime configuration
pub mod config;
pub mod demo;
pub mod supervise;
pub mod up;
// issue 24: study labels, `tandem stats`, `tandem journal foxglove`
pub mod foxglove;
pub mod stats;
pub mod study;
