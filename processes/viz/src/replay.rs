//! Replaying a journal into a [`VizLogger`]: every state (with its hulls) and event on the
//! `seq` timeline, the recorded controller frames through the interaction grammar (poses,
//! rays, selection, visibility of nested hulls, refusals), and, for an exported journal, the
//! plan (or why planning failed), made by the planner the caller passes in (a [`Planner`]:
//! tandem-viz does not depend on tandem-planner).

use tandem_journal::{Journal, State};
use tandem_robot::plan::Plan;
use tandem_robot::problem::PlanningProblem;
use tandem_xr::session::META_GRAMMAR_SETTINGS;
use tandem_xr::{FrameRecord, Grammar, GrammarSettings, SceneGeometry};

use crate::{SceneHulls, VizError, VizLogger};

/// What to replay.
#[derive(Debug, Clone, Default)]
pub struct ReplayOptions {
    /// Stop after this event (default: the last).
    pub until: Option<u64>,
    /// Do not plan an exported hierarchy.
    pub skip_plan: bool,
    /// Seed of the planner.
    pub plan_seed: u64,
    /// The poses the plan is made from and for, in scene order: the simulator's settled starts
    /// and targets, as in the live pipeline (tandem-sim settles, tandem-planner plans with
    /// them). `None`: the authored poses.
    pub settled: Option<tandem_robot::problem::SettledPoses>,
}

/// Plans an assembly spec with a seed (the caller's planner: `tandem_planner::plan::try_plan`
/// with the UR5); `Err` says why there is no plan.
pub type Planner<'a> = &'a dyn Fn(&PlanningProblem, u64) -> Result<Plan, String>;

/// What became of planning.
#[derive(Debug, Clone)]
pub enum PlanOutcome {
    /// The hierarchy (as of the last replayed event) was not exported: nothing to plan.
    NotExported,
    /// Planning was not asked for.
    Skipped,
    /// The plan, logged.
    Planned(Box<Plan>),
    /// Why there is no plan (logged as an ERROR TextLog).
    Failed(String),
}

/// What a replay logged.
#[derive(Debug, Clone)]
pub struct ReplayReport {
    /// The seq of the last state logged.
    pub last_seq: u64,
    /// Session time of that state (ns).
    pub last_time_ns: u64,
    /// Controller frames logged.
    pub frames: u64,
    /// Commands the grammar issued that the hierarchy refused (logged as rejections).
    pub refused: u64,
    /// Planning.
    pub plan: PlanOutcome,
    /// The state replayed to.
    pub state: State,
}

/// Replays `journal` into `viz`, planning an exported hierarchy with `planner` (unless
/// `opts.skip_plan`); `progress(done, total)` is called as events are replayed.
pub fn replay_journal(
    journal: &Journal,
    viz: &mut VizLogger,
    opts: &ReplayOptions,
    planner: Planner<'_>,
    progress: &mut dyn FnMut(u64, u64),
) -> Result<ReplayReport, VizError> {
    let last = journal.len();
    let until = match opts.until {
        Some(u) if u > last => {
            return Err(VizError::Input(format!(
                "{}: --until {u} is past the last event ({last})",
                journal.name()
            )))
        }
        Some(u) => u,
        None => last,
    };
    let events = journal.events();
    // the session's hull rule and padding, as its journal records them
    let padding = tandem_hull::padding_from_metadata(&journal.meta, &journal.scene)
        .map_err(|e| VizError::Input(format!("{}: {e}", journal.name())))?;
    let mut hulls = SceneHulls::try_new(&journal.scene, padding)?;
    let mut state = journal.initial_state();
    let mut time_ns = 0u64;
    let set = hulls.try_update(&state)?;
    viz.log_state(0, 0, &state, &set)?;

    // Applies the next recorded event and logs it.
    let mut advance = |state: &mut State, time_ns: &mut u64, viz: &mut VizLogger| -> Result<(), VizError> {
        let Some(le) = events.get(state.seq as usize) else {
            return Err(VizError::Input(format!("{}: no event after seq {}", journal.name(), state.seq)));
        };
        state.try_apply(&le.event.edit).map_err(|r| {
            VizError::Input(format!("{}: event {} does not replay: {r}", journal.name(), le.event.seq))
        })?;
        *time_ns = le.event.time_ns;
        let set = hulls.try_update(state)?;
        viz.log_state(state.seq, *time_ns, state, &set)?;
        viz.log_event(&le.event)?;
        progress(state.seq, until);
        Ok(())
    };

    let mut frames = 0u64;
    let mut refused = 0u64;
    let settings = match journal.meta.get(META_GRAMMAR_SETTINGS) {
        Some(json) => Some(serde_json::from_str::<GrammarSettings>(json).map_err(|e| {
            VizError::Input(format!("{}: the recorded grammar settings do not decode: {e}", journal.name()))
        })?),
        None => None,
    };
    if let (Some(settings), false) = (settings, journal.frames().is_empty()) {
        let geometry = SceneGeometry::try_with_padding(&journal.scene, padding)
            .map_err(|e| VizError::Input(format!("{}: {e}", journal.name())))?;
        let mut grammar = Grammar::new(geometry, settings);
        'frames: for (index, m) in journal.frames().iter().enumerate() {
            let record: FrameRecord = serde_json::from_slice(journal.message_bytes(m)).map_err(|e| {
                VizError::Input(format!("{}: frame {index} does not decode: {e}", journal.name()))
            })?;
            if record.state_seq > until {
                break;
            }
            while state.seq < record.state_seq {
                advance(&mut state, &mut time_ns, viz)?;
            }
            let out = grammar.step(&record.frame, &state);
            viz.log_frame(state.seq, &record.frame, Some(&out))?;
            frames += 1;
            for issued in &out.commands {
                match state.try_command(&issued.command) {
                    Ok(_) => {
                        grammar.report(issued, Ok(()));
                        if state.seq >= until {
                            break 'frames;
                        }
                        advance(&mut state, &mut time_ns, viz)?;
                    }
                    Err(r) => {
                        refused += 1;
                        viz.log_rejection(state.seq, record.frame.time_ns, Some(issued.hand), &r.to_string())?;
                        grammar.report(issued, Err(&r));
                    }
                }
            }
        }
    }
    while state.seq < until {
        advance(&mut state, &mut time_ns, viz)?;
    }

    let plan = if !state.is_exported() {
        PlanOutcome::NotExported
    } else if opts.skip_plan {
        PlanOutcome::Skipped
    } else {
        let attempt = tandem_robot::spec::try_problem(&journal.scene, &state)
            .map_err(|e| e.to_string())
            .and_then(|mut problem| {
                if let Some(settled) = &opts.settled {
                    problem.try_set_settled(settled).map_err(|e| e.to_string())?;
                }
                planner(&problem, opts.plan_seed)
            });
        match attempt {
            Ok(plan) => {
                viz.log_plan(state.seq, time_ns, &plan)?;
                PlanOutcome::Planned(Box::new(plan))
            }
            Err(reason) => {
                viz.log_plan_failure(state.seq, time_ns, &reason)?;
                PlanOutcome::Failed(reason)
            }
        }
    };
    Ok(ReplayReport { last_seq: state.seq, last_time_ns: time_ns, frames, refused, plan, state })
}
