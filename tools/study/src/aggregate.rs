//! Sessions flattened into named scalar measures, summarised by study condition, and written
//! as CSV (one row per session).

use std::collections::BTreeMap;

use serde::Serialize;

use crate::session::{median, SessionStats};

/// The condition of sessions recorded without one.
pub const NO_CONDITION: &str = "(none)";

/// The scalar measures of a session by name (`edits_by_kind.undo`, `hands.travel_left_m`,
/// ...); a measure the session does not have (no export, no frames) is left out.
pub fn flatten(s: &SessionStats) -> BTreeMap<String, f64> {
    let mut m = BTreeMap::new();
    let mut put = |k: &str, v: Option<f64>| {
        if let Some(v) = v {
            m.insert(k.to_string(), v);
        }
    };
    put("frames", Some(s.frames as f64));
    put("events", Some(s.events as f64));
    put("duration_s", Some(s.duration_s));
    put("first_edit_s", s.first_edit_s);
    put("time_to_export_s", s.time_to_export_s);
    put("undo", Some(s.undo as f64));
    put("redo", Some(s.redo as f64));
    put("refusals", s.refusals.map(|r| r as f64));
    put("groups_created", Some(s.groups_created as f64));
    put("mean_group_span_s", s.mean_group_span_s);
    put("nesting_levels", Some(s.nesting_levels as f64));
    for (k, v) in &s.edits_by_kind {
        put(&format!("edits_by_kind.{k}"), Some(*v as f64));
    }
    if let Some(r) = &s.refusals_by_reason {
        for (k, v) in r {
            put(&format!("refusals_by_reason.{k}"), Some(*v as f64));
        }
    }
    let md = &s.modes;
    for (k, v) in [
        ("created_relative", md.created_relative),
        ("created_absolute", md.created_absolute),
        ("toggles_to_absolute", md.toggles_to_absolute),
        ("toggles_to_relative", md.toggles_to_relative),
        ("final_relative", md.final_relative),
        ("final_absolute", md.final_absolute),
    ] {
        put(&format!("modes.{k}"), Some(v as f64));
    }
    if let Some(h) = &s.hands {
        for (k, v) in [
            ("commands_left", h.commands_left as f64),
            ("commands_right", h.commands_right as f64),
            ("commands_bimanual", h.commands_bimanual as f64),
            ("commands_one_hand", h.commands_one_hand as f64),
            ("left_only_s", h.left_only_s),
            ("right_only_s", h.right_only_s),
            ("both_s", h.both_s),
            ("travel_left_m", h.travel_left_m),
            ("travel_right_m", h.travel_right_m),
            ("travel_head_m", h.travel_head_m),
        ] {
            put(&format!("hands.{k}"), Some(v));
        }
    }
    let i = &s.idle;
    put("idle.gaps", Some(i.gaps as f64));
    put("idle.total_s", Some(i.total_s));
    put("idle.longest_s", Some(i.longest_s));
    put("idle.median_s", Some(i.median_s));
    m
}

/// A measure over the sessions of a condition that have it.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Summary {
    /// Sessions with the measure.
    pub n: usize,
    /// Mean.
    pub mean: f64,
    /// Sample standard deviation (n − 1); `None` for one session.
    pub sd: Option<f64>,
    /// Smallest.
    pub min: f64,
    /// Median.
    pub median: f64,
    /// Largest.
    pub max: f64,
}

impl Summary {
    /// The summary of some values; `None` when there are none.
    pub fn of(values: &[f64]) -> Option<Summary> {
        let n = values.len();
        let median = median(values)?;
        let mean = values.iter().sum::<f64>() / n as f64;
        let sd = (n > 1).then(|| {
            (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt()
        });
        Some(Summary {
            n,
            mean,
            sd,
            min: values.iter().copied().fold(f64::INFINITY, f64::min),
            median,
            max: values.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        })
    }
}

/// The sessions of one condition.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ConditionStats {
    /// The condition ([`NO_CONDITION`] for sessions without one).
    pub condition: String,
    /// Sessions.
    pub sessions: usize,
    /// Their journals, in the order given.
    pub journals: Vec<String>,
    /// Each measure.
    pub measures: BTreeMap<String, Summary>,
}

/// The condition a session counts under.
pub fn condition_of(s: &SessionStats) -> &str {
    s.study.condition.as_deref().unwrap_or(NO_CONDITION)
}

/// Sessions grouped by condition (sorted by name), each measure summarised.
pub fn aggregate(sessions: &[SessionStats]) -> Vec<ConditionStats> {
    let mut by: BTreeMap<&str, Vec<&SessionStats>> = BTreeMap::new();
    for s in sessions {
        by.entry(condition_of(s)).or_default().push(s);
    }
    by.into_iter()
        .map(|(condition, list)| {
            let mut values: BTreeMap<String, Vec<f64>> = BTreeMap::new();
            for s in &list {
                for (k, v) in flatten(s) {
                    values.entry(k).or_default().push(v);
                }
            }
            ConditionStats {
                condition: condition.to_string(),
                sessions: list.len(),
                journals: list.iter().map(|s| s.journal.clone()).collect(),
                measures: values
                    .into_iter()
                    .filter_map(|(k, v)| Summary::of(&v).map(|s| (k, s)))
                    .collect(),
            }
        })
        .collect()
}

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// One CSV row per session: journal, session, scene, participant, condition, task, then every
/// measure any session has (sorted by name; empty where a session lacks it).
pub fn to_csv(sessions: &[SessionStats]) -> String {
    let flat: Vec<BTreeMap<String, f64>> = sessions.iter().map(flatten).collect();
    let mut keys: Vec<&String> = flat.iter().flat_map(|m| m.keys()).collect();
    keys.sort();
    keys.dedup();
    let mut out = String::from("journal,session,scene,participant,condition,task");
    for k in &keys {
        out.push(',');
        out.push_str(k);
    }
    out.push('\n');
    for (s, m) in sessions.iter().zip(&flat) {
        let labels = [&s.study.participant, &s.study.condition, &s.study.task];
        let mut row: Vec<String> = [s.journal.as_str(), s.session.as_str(), s.scene.as_str()]
            .iter()
            .map(|v| csv_field(v))
            .collect();
        row.extend(
            labels
                .iter()
                .map(|l| l.as_deref().map(csv_field).unwrap_or_default()),
        );
        row.extend(
            keys.iter()
                .map(|k| m.get(*k).map(|v| v.to_string()).unwrap_or_default()),
        );
        out.push_str(&row.join(","));
        out.push('\n');
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_summary_has_the_sample_sd_and_the_median() {
        let s = Summary::of(&[1.0, 2.0, 3.0, 10.0]).expect("summary");
        assert_eq!(
            (s.n, s.min, s.max, s.median, s.mean),
            (4, 1.0, 10.0, 2.5, 4.0)
        );
        // sum of squares 9 + 4 + 1 + 36 = 50, / 3
        assert!((s.sd.expect("sd") - (50.0f64 / 3.0).sqrt()).abs() < 1e-12);
        assert_eq!(Summary::of(&[2.0]).expect("one").sd, None);
        assert!(Summary::of(&[]).is_none());
        assert_eq!(csv_field("a,b"), "\"a,b\"");
        assert_eq!(csv_field("say \"x\""), "\"say \"\"x\"\"\"");
    }
}
