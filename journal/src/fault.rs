//! Fault switches: faults the test suite turns on (`TANDEM_FAULT=NAME[,NAME]`) to show that a
//! test guarding a claim fails when the claim is false. Nothing else sets them; unset (the
//! normal case) they cost one environment lookup where they are read. docs/testing.md lists
//! each switch, the code it breaks and the test that must then fail.

/// The environment variable holding the active switches, comma-separated.
pub const FAULT_ENV: &str = "TANDEM_FAULT";

/// One fault the tests can inject.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Fault {
    /// `planner-fails`: `tandem_planner::plan::try_plan` returns an error for every problem.
    PlannerFails,
    /// `journal-ack-before-sync`: the journal writer returns (acknowledges) an edit before its
    /// record is fsync'd; the sync happens at the start of the next append.
    JournalAckBeforeSync,
    /// `kill-after-session`: tests/fault.rs waits for the session to finish before its kills.
    KillAfterSession,
}

impl Fault {
    /// Every switch.
    pub const ALL: [Fault; 3] = [Fault::PlannerFails, Fault::JournalAckBeforeSync, Fault::KillAfterSession];

    /// The switch's name in [`FAULT_ENV`].
    pub fn name(self) -> &'static str {
        match self {
            Fault::PlannerFails => "planner-fails",
            Fault::JournalAckBeforeSync => "journal-ack-before-sync",
            Fault::KillAfterSession => "kill-after-session",
        }
    }

    /// Whether the switch is on in this process's environment.
    pub fn is_set(self) -> bool {
        std::env::var(FAULT_ENV).is_ok_and(|v| v.split(',').any(|n| n.trim() == self.name()))
    }
}
