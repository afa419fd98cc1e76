//! Study labels: the participant, condition and task a session was recorded under, kept in the
//! journal's `tandem` metadata record (keys `study.participant`, `study.condition`,
//! `study.task`). A label is written only when it is given, so an unlabelled session's journal
//! is byte-identical to one recorded before labels existed. `tandem stats` groups sessions by
//! their condition.

use std::collections::BTreeMap;

use super::format::{META_STUDY_CONDITION, META_STUDY_PARTICIPANT, META_STUDY_TASK};
use super::Journal;

/// The longest label accepted, in characters.
pub const MAX_LABEL_CHARS: usize = 128;

/// A study's labels of one session; each is optional.
#[derive(
    Clone, Debug, Default, PartialEq, Eq, PartialOrd, Ord, serde::Serialize, serde::Deserialize,
)]
pub struct StudyLabels {
    /// Who did the session (e.g. `P07`).
    pub participant: Option<String>,
    /// The study condition (e.g. `relative-first` or `absolute-only`).
    pub condition: Option<String>,
    /// The task (e.g. `gear-train`).
    pub task: Option<String>,
}

/// A label that cannot be recorded, or labels that disagree with a journal's.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum StudyLabelError {
    /// Empty, too long, or with control characters.
    #[error("the {which} label {value:?} is unusable: {reason}")]
    Bad {
        /// `participant`, `condition` or `task`.
        which: &'static str,
        /// The label as given.
        value: String,
        /// Why.
        reason: String,
    },
    /// A resumed journal records another label.
    #[error("the journal records {which} {recorded:?}, but this session was started with {given:?}: resume it without the label or with the recorded one")]
    Conflict {
        /// `participant`, `condition` or `task`.
        which: &'static str,
        /// In the journal.
        recorded: String,
        /// Asked for.
        given: String,
    },
}

fn check(which: &'static str, value: Option<String>) -> Result<Option<String>, StudyLabelError> {
    let Some(value) = value else { return Ok(None) };
    let bad = |reason: String| StudyLabelError::Bad {
        which,
        value: value.clone(),
        reason,
    };
    if value.trim().is_empty() {
        return Err(bad("it is empty; leave the label out instead".into()));
    }
    if value.trim() != value {
        return Err(bad("it starts or ends with white space".into()));
    }
    if value.chars().count() > MAX_LABEL_CHARS {
        return Err(bad(format!(
            "it is longer than {MAX_LABEL_CHARS} characters"
        )));
    }
    if value.chars().any(char::is_control) {
        return Err(bad("it holds a control character (a newline or tab)".into()));
    }
    Ok(Some(value))
}

impl StudyLabels {
    /// Checks the labels: each given one must be non-empty, without surrounding white space or
    /// control characters, and at most [`MAX_LABEL_CHARS`] long.
    pub fn try_new(
        participant: Option<String>,
        condition: Option<String>,
        task: Option<String>,
    ) -> Result<StudyLabels, StudyLabelError> {
        Ok(StudyLabels {
            participant: check("participant", participant)?,
            condition: check("condition", condition)?,
            task: check("task", task)?,
        })
    }

    /// Whether no label is given.
    pub fn is_empty(&self) -> bool {
        self.participant.is_none() && self.condition.is_none() && self.task.is_none()
    }

    /// The given labels as (metadata key, value), in key order of the record.
    pub fn entries(&self) -> Vec<(&'static str, &str)> {
        [
            (META_STUDY_CONDITION, &self.condition),
            (META_STUDY_PARTICIPANT, &self.participant),
            (META_STUDY_TASK, &self.task),
        ]
        .into_iter()
        .filter_map(|(k, v)| v.as_deref().map(|v| (k, v)))
        .collect()
    }

    /// Adds the given labels to a metadata map (nothing for labels not given).
    pub fn record(&self, meta: &mut BTreeMap<String, String>) {
        for (k, v) in self.entries() {
            meta.insert(k.to_string(), v.to_string());
        }
    }

    /// The labels a metadata map records.
    pub fn from_meta(meta: &BTreeMap<String, String>) -> StudyLabels {
        StudyLabels {
            participant: meta.get(META_STUDY_PARTICIPANT).cloned(),
            condition: meta.get(META_STUDY_CONDITION).cloned(),
            task: meta.get(META_STUDY_TASK).cloned(),
        }
    }

    /// Checks labels given for a resumed session against the ones its journal records: a
    /// label given must be the recorded one (a label not given keeps what is recorded).
    pub fn check_against(&self, recorded: &StudyLabels) -> Result<(), StudyLabelError> {
        for (which, given, rec) in [
            ("participant", &self.participant, &recorded.participant),
            ("condition", &self.condition, &recorded.condition),
            ("task", &self.task, &recorded.task),
        ] {
            if let Some(g) = given {
                if rec.as_ref() != Some(g) {
                    return Err(StudyLabelError::Conflict {
                        which,
                        recorded: rec.clone().unwrap_or_else(|| "no label".into()),
                        given: g.clone(),
                    });
                }
            }
        }
        Ok(())
    }
}

impl std::fmt::Display for StudyLabels {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let parts: Vec<String> = [
            ("participant", &self.participant),
            ("condition", &self.condition),
            ("task", &self.task),
        ]
        .into_iter()
        .filter_map(|(k, v)| v.as_ref().map(|v| format!("{k} {v}")))
        .collect();
        if parts.is_empty() {
            write!(f, "no study labels")
        } else {
            write!(f, "{}", parts.join(", "))
        }
    }
}

impl Journal {
    /// The study labels the journal records.
    pub fn study(&self) -> StudyLabels {
        StudyLabels::from_meta(&self.meta)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn s(v: &str) -> Option<String> {
        Some(v.to_string())
    }

    #[test]
    fn labels_round_trip_through_metadata_and_only_given_ones_are_written() {
        let l = StudyLabels::try_new(s("P07"), s("relative"), None).expect("labels");
        let mut meta = BTreeMap::new();
        l.record(&mut meta);
        assert_eq!(meta.len(), 2);
        assert_eq!(meta["study.participant"], "P07");
        assert_eq!(StudyLabels::from_meta(&meta), l);
        let mut empty = BTreeMap::new();
        StudyLabels::default().record(&mut empty);
        assert!(empty.is_empty());
        assert_eq!(l.to_string(), "participant P07, condition relative");
    }

    #[test]
    fn unusable_labels_are_refused_with_the_reason() {
        for (bad, why) in [
            ("", "empty"),
            ("  ", "empty"),
            (" P1", "white space"),
            ("a\nb", "control"),
        ] {
            let e = StudyLabels::try_new(s(bad), None, None).expect_err(bad);
            assert!(e.to_string().contains(why), "{e}");
        }
        let long = "x".repeat(MAX_LABEL_CHARS + 1);
        assert!(StudyLabels::try_new(None, None, Some(long)).is_err());
        assert!(StudyLabels::try_new(None, None, Some("x".repeat(MAX_LABEL_CHARS))).is_ok());
    }

    #[test]
    fn a_resumed_session_keeps_its_labels() {
        let rec = StudyLabels::try_new(s("P1"), s("absolute"), None).expect("labels");
        assert!(StudyLabels::default().check_against(&rec).is_ok());
        assert!(StudyLabels::try_new(s("P1"), None, None)
            .expect("l")
            .check_against(&rec)
            .is_ok());
        let e = StudyLabels::try_new(None, s("relative"), None)
            .expect("l")
            .check_against(&rec)
            .expect_err("conflict");
        assert!(
            e.to_string().contains("records condition \"absolute\""),
            "{e}"
        );
        let e = StudyLabels::try_new(None, None, s("t"))
            .expect("l")
            .check_against(&rec)
            .expect_err("conflict");
        assert!(e.to_string().contains("no label"), "{e}");
    }
}
