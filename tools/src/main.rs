//! `tandem`: the command-line tool.
fn main() {}
