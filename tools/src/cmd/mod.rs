//! The subcommands of `tandem`.

pub mod hull;
pub mod inspect;
pub mod journal;
pub mod plan;
pub mod replay;
pub mod render;
pub mod run;
