//! The exit codes of `tandem`, one scheme for every subcommand (docs/cli.md, "Exit codes").

use std::fmt;

/// The command did what was asked.
pub const OK: u8 = 0;
/// The command could not do it: unreadable or invalid input, a file that could not be
/// written, a process that failed, a timeout. The message on stderr says why.
pub const ERROR: u8 = 1;
/// The command line was wrong (clap's own code: unknown flag, missing argument).
pub const USAGE: u8 = 2;
/// The session ran, but planning found no plan or the plan failed in simulation
/// (`tandem demo`, `tandem plan`).
pub const PLAN_FAILED: u8 = 3;
/// A check found a fault: a journal that is damaged or does not replay to its recorded
/// hashes (`tandem journal verify`), a demo whose multi-process journal or recording is not
/// what the one-process run gives (`tandem demo`).
pub const CHECK_FAILED: u8 = 4;

/// A failure that exits with its own code (any other error exits with [`ERROR`]).
#[derive(Debug)]
pub struct Failure {
    /// The exit code.
    pub code: u8,
    /// What failed, for people.
    pub message: String,
}

impl fmt::Display for Failure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for Failure {}

/// An error that exits with [`PLAN_FAILED`].
pub fn plan_failed(message: impl Into<String>) -> anyhow::Error {
    Failure {
        code: PLAN_FAILED,
        message: message.into(),
    }
    .into()
}

/// An error that exits with [`CHECK_FAILED`].
pub fn check_failed(message: impl Into<String>) -> anyhow::Error {
    Failure {
        code: CHECK_FAILED,
        message: message.into(),
    }
    .into()
}

/// The exit code of an error: that of the [`Failure`] in its chain, else [`ERROR`].
pub fn code_of(e: &anyhow::Error) -> u8 {
    e.chain()
        .find_map(|c| c.downcast_ref::<Failure>())
        .map_or(ERROR, |f| f.code)
}

#[cfg(test)]
mod tests {
    use super::*;
    use anyhow::Context;

    #[test]
    fn a_failure_keeps_its_code_under_context_and_other_errors_exit_1() {
        let e = Err::<(), _>(check_failed("bad hash"))
            .context("verifying x.mcap")
            .expect_err("failed");
        assert_eq!(code_of(&e), CHECK_FAILED);
        assert_eq!(format!("{e:#}"), "verifying x.mcap: bad hash");
        assert_eq!(code_of(&anyhow::anyhow!("no such file")), ERROR);
        assert_eq!(code_of(&plan_failed("no IK")), PLAN_FAILED);
        let codes = [OK, ERROR, USAGE, PLAN_FAILED, CHECK_FAILED];
        let mut unique = codes.to_vec();
        unique.sort_unstable();
        unique.dedup();
        assert_eq!(unique.len(), codes.len(), "distinct codes");
    }
}
