//! The subcommands of `tandem`.

pub mod inspect;
pub mod journal;
