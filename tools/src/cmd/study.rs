//! The study labels of `tandem up` and `tandem run` (`--participant`, `--condition`,
//! `--task`, or `[study]` in the configuration), recorded in the journal's metadata.

use std::ffi::OsString;

use anyhow::Context;
use tandem_journal::journal::StudyLabels;

use super::config::StudyConfig;

/// The study flags.
#[derive(Clone, Debug, Default, clap::Args)]
pub struct StudyArgs {
    /// Study label: who does the session (recorded as `study.participant`; or study.participant
    /// in the configuration).
    #[arg(long, value_name = "LABEL")]
    pub participant: Option<String>,
    /// Study label: the condition, e.g. the specification technique (`study.condition`);
    /// `tandem stats` aggregates sessions by it.
    #[arg(long, value_name = "LABEL")]
    pub condition: Option<String>,
    /// Study label: the task (`study.task`).
    #[arg(long, value_name = "LABEL")]
    pub task: Option<String>,
}

impl StudyArgs {
    /// The labels: each flag over the configuration's `[study]`, checked.
    pub fn resolve(&self, config: &StudyConfig) -> anyhow::Result<StudyLabels> {
        StudyLabels::try_new(
            self.participant
                .clone()
                .or_else(|| config.participant.clone()),
            self.condition.clone().or_else(|| config.condition.clone()),
            self.task.clone().or_else(|| config.task.clone()),
        )
        .context(
            "the study labels (--participant, --condition, --task or [study] in the configuration)",
        )
    }
}

/// The flags that pass labels on to tandem-hierarchy (none for labels not given).
pub fn hierarchy_args(labels: &StudyLabels) -> Vec<OsString> {
    let mut out = Vec::new();
    for (flag, v) in [
        ("--participant", &labels.participant),
        ("--condition", &labels.condition),
        ("--task", &labels.task),
    ] {
        if let Some(v) = v {
            out.push(flag.into());
            out.push(v.into());
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flags_override_the_configuration_and_reach_the_hierarchy() {
        let config = StudyConfig {
            participant: Some("P1".into()),
            condition: Some("relative".into()),
            task: None,
        };
        let args = StudyArgs {
            condition: Some("absolute".into()),
            ..StudyArgs::default()
        };
        let labels = args.resolve(&config).expect("labels");
        assert_eq!(labels.participant.as_deref(), Some("P1"));
        assert_eq!(labels.condition.as_deref(), Some("absolute"));
        assert_eq!(labels.task, None);
        let a: Vec<String> = hierarchy_args(&labels)
            .into_iter()
            .map(|s| s.into_string().expect("utf-8"))
            .collect();
        assert_eq!(a, ["--participant", "P1", "--condition", "absolute"]);
        assert!(hierarchy_args(&StudyLabels::default()).is_empty());
        let bad = StudyArgs {
            task: Some(String::new()),
            ..StudyArgs::default()
        };
        let e = bad.resolve(&StudyConfig::default()).expect_err("empty");
        assert!(format!("{e:#}").contains("task label"), "{e:#}");
    }
}
