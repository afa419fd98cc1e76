//! Property tests: random command sequences keep every invariant after every step, the
//! journal written from each sequence replays to the same hash at every seq (through
//! snapshots too), and undo followed by redo returns the same hash.

mod common;

use glam::{DQuat, DVec3};
use proptest::prelude::*;
use tandem_journal::journal::{Durability, JournalOptions};
use tandem_journal::{apply, check_invariants, Edit, GroupId, Journal, JournalError, JournalWriter, Mode, Pose};

#[derive(Clone, Debug)]
enum Op {
    Create(usize, Option<usize>),
    Add(u32, usize),
    Nest(u32, u32),
    Wrap(u32, u32),
    Delete(u32),
    Toggle(u32, bool),
    ObjectPose(usize, [f64; 4], bool),
    GroupPose(u32, [f64; 4]),
    Export,
    Undo,
    Redo,
}

fn op() -> impl Strategy<Value = Op> {
    let obj = 0usize..7; // 5 objects in the scene; 5 and 6 name unknown objects
    let grp = 0u32..9;
    let v4 = prop::array::uniform4(-1.0f64..1.0);
    prop_oneof![
        4 => (obj.clone(), prop::option::of(obj.clone())).prop_map(|(a, b)| Op::Create(a, b)),
        3 => (grp.clone(), obj.clone()).prop_map(|(g, o)| Op::Add(g, o)),
        3 => (grp.clone(), grp.clone()).prop_map(|(p, c)| Op::Nest(p, c)),
        2 => (grp.clone(), grp.clone()).prop_map(|(a, b)| Op::Wrap(a, b)),
        2 => grp.clone().prop_map(Op::Delete),
        2 => (grp.clone(), any::<bool>()).prop_map(|(g, m)| Op::Toggle(g, m)),
        3 => (obj, v4.clone(), prop::bool::weighted(0.05)).prop_map(|(o, v, nan)| Op::ObjectPose(o, v, nan)),
        2 => (grp, v4).prop_map(|(g, v)| Op::GroupPose(g, v)),
        1 => Just(Op::Export),
        3 => Just(Op::Undo),
        2 => Just(Op::Redo),
    ]
}

fn name(i: usize) -> String {
    ["shaft_in", "shaft_out", "gear_a", "gear_b", "gear_c", "ghost", "gear_z"][i].to_string()
}

fn pose(v: [f64; 4]) -> Pose {
    Pose::new(DVec3::new(v[0], v[1], v[2].abs() * 0.2), DQuat::from_rotation_z(v[3] * 3.0) * DQuat::from_rotation_x(v[0]))
}

fn edit(op: &Op, next: GroupId) -> Edit {
    match op.clone() {
        Op::Create(a, b) => Edit::CreateGroup {
            group: next,
            objects: std::iter::once(name(a)).chain(b.map(name)).collect(),
            mode: Mode::Relative,
        },
        Op::Add(g, o) => Edit::AddObject { group: GroupId(g), object: name(o) },
        Op::Nest(p, c) => Edit::Nest { parent: GroupId(p), child: GroupId(c) },
        Op::Wrap(a, b) => Edit::Wrap { group: next, first: GroupId(a), second: GroupId(b), mode: Mode::Relative },
        Op::Delete(g) => Edit::DeleteGroup { group: GroupId(g) },
        Op::Toggle(g, abs) => Edit::SetMode { group: GroupId(g), mode: if abs { Mode::Absolute } else { Mode::Relative } },
        Op::ObjectPose(o, v, nan) => {
            let mut p = pose(v);
            if nan {
                p.translation.x = f64::NAN;
            }
            Edit::SetObjectPose { object: name(o), pose: p }
        }
        Op::GroupPose(g, v) => Edit::SetGroupPose { group: GroupId(g), pose: pose(v) },
        Op::Export => Edit::Export,
        Op::Undo => Edit::Undo,
        Op::Redo => Edit::Redo,
    }
}

/// One random sequence: invariants after every step, undo/redo, the journal written from it
/// replayed at every seq, and its verification.
fn check_sequence(ops: &[Op]) -> Result<(), TestCaseError> {
    let scene = common::gear_train();
    let dir = common::scratch_dir();
    let path = dir.path().join("j.mcap");
    let options = JournalOptions { snapshot_interval: 4, durability: Durability::Buffered, ..JournalOptions::default() };
    let mut writer = JournalWriter::create(&path, &scene, options).expect("create journal");
    let mut state = common::state(&scene);
    let mut hashes = vec![state.hash_hex()];
    for (i, op) in ops.iter().enumerate() {
        let e = edit(op, state.next_group_id());
        match apply(&state, &e) {
            Ok(next) => {
                check_invariants(&next).map_err(|v| TestCaseError::fail(format!("after {e:?}: {v}")))?;
                prop_assert_eq!(next.seq, state.seq + 1);
                let ev = writer.append_edit(i as u64 * 1_000_000, &e).expect("accepted edit is written");
                prop_assert_eq!(&ev.state_hash, &next.hash_hex());
                state = next;
                hashes.push(state.hash_hex());
                // undo then redo returns to the same hash
                if let Ok(undone) = apply(&state, &Edit::Undo) {
                    check_invariants(&undone).map_err(|v| TestCaseError::fail(format!("after undo: {v}")))?;
                    let redone = apply(&undone, &Edit::Redo).expect("redo after undo");
                    prop_assert_eq!(redone.hash_hex(), state.hash_hex());
                }
            }
            Err(rejection) => {
                prop_assert!(!rejection.to_string().is_empty());
                // the writer refuses it too and writes nothing
                let refused = writer.append_edit(i as u64, &e);
                prop_assert!(matches!(refused, Err(JournalError::Rejected(_))));
            }
        }
    }
    let final_state = writer.finish().expect("finish");
    prop_assert_eq!(final_state.hash_hex(), state.hash_hex());
    let journal = Journal::open(&path).expect("the journal opens");
    prop_assert_eq!(journal.len() as usize, hashes.len() - 1);
    for (seq, h) in hashes.iter().enumerate() {
        let s = journal.state_at(seq as u64).expect("state_at");
        prop_assert_eq!(&s.hash_hex(), h, "seq {}", seq);
    }
    let report = journal.verify().expect("verify");
    prop_assert_eq!(report.final_hash, state.hash_hex());
    Ok(())
}

// 10,000 random sequences in all, as four tests of 2,500 (each with its own random stream), so
// that a parallel test runner spreads them over the machine's cores.
proptest! {
    #![proptest_config(ProptestConfig { cases: 2_500, ..ProptestConfig::default() })]

    #[test]
    fn random_sequences_keep_invariants_and_replay_1(ops in prop::collection::vec(op(), 1..40)) {
        check_sequence(&ops)?;
    }

    #[test]
    fn random_sequences_keep_invariants_and_replay_2(ops in prop::collection::vec(op(), 1..40)) {
        check_sequence(&ops)?;
    }

    #[test]
    fn random_sequences_keep_invariants_and_replay_3(ops in prop::collection::vec(op(), 1..40)) {
        check_sequence(&ops)?;
    }

    #[test]
    fn random_sequences_keep_invariants_and_replay_4(ops in prop::collection::vec(op(), 1..40)) {
        check_sequence(&ops)?;
    }
}
