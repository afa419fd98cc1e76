//! The lockstep client against a fake hierarchy (the reducer, as the hierarchy's journal
//! writer uses it) over a fake wire that can lose messages: no iceoryx2.

use std::collections::{BTreeSet, VecDeque};
use std::path::Path;

use tandem_hull::{scene_padding, PaddingOverrides};
use tandem_ipc_types::{command_from_wire, frame_kind, EditAckMsg, FrameMsg, HashText, StateHeader, LAYOUT_VERSION};
use tandem_journal::State;

use super::{LockstepClient, LockstepError, Reply, RESEND_TICKS};
use crate::grammar::GrammarSettings;
use crate::script::Script;
use crate::source::SourceError;

fn script() -> Script {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/scripts/gear-train.script");
    Script::try_load(&path).unwrap()
}

fn client(script: &Script) -> LockstepClient {
    let padding = scene_padding(&script.scene, &PaddingOverrides::default());
    LockstepClient::scripted(script.clone(), GrammarSettings::default(), padding).unwrap()
}

/// The hierarchy's side of the protocol: the journal's state and frame count.
#[derive(Clone, Debug)]
struct Hierarchy {
    epoch: u64,
    state: State,
    frames: u64,
    finished: bool,
}

impl Hierarchy {
    fn new(script: &Script) -> Hierarchy {
        Hierarchy { epoch: 1, state: State::new(&script.scene), frames: 0, finished: false }
    }

    /// Handles a frame: `None` for one that is not the next (a duplicate).
    fn handle(&mut self, msg: &FrameMsg) -> Option<EditAckMsg> {
        if self.finished || msg.frame_index != self.frames + 1 {
            return None;
        }
        let mut ack = EditAckMsg { layout_version: LAYOUT_VERSION, epoch: self.epoch, frame_index: msg.frame_index, ..EditAckMsg::default() };
        if msg.kind == frame_kind::END {
            self.finished = true;
            ack.finished = 1;
        } else {
            for (i, wire) in msg.commands[..msg.command_count as usize].iter().enumerate() {
                let command = command_from_wire(wire).unwrap();
                let next = self.state.decide(&command).and_then(|edit| {
                    let mut next = self.state.clone();
                    next.try_apply(&edit).map(|()| next)
                });
                if let Ok(next) = next {
                    self.state = next;
                    ack.results[i].accepted = 1;
                    ack.results[i].seq = self.state.seq;
                }
            }
            ack.result_count = msg.command_count;
            self.frames += 1;
        }
        ack.state_seq = self.state.seq;
        ack.state_hash = HashText::lossy(&self.state.hash_hex());
        Some(ack)
    }

    fn header(&self) -> StateHeader {
        StateHeader {
            layout_version: LAYOUT_VERSION,
            epoch: self.epoch,
            seq: self.state.seq,
            frames_journaled: if self.finished { u64::MAX } else { self.frames },
            finished: u32::from(self.finished),
            exported: u32::from(self.state.is_exported()),
            state_hash: HashText::lossy(&self.state.hash_hex()),
        }
    }
}

/// What reaches xr.
#[derive(Debug)]
enum ToXr {
    Ack(Box<EditAckMsg>),
    State(StateHeader),
}

/// The wire between xr and the hierarchy: what xr sent, what is on its way to xr, what gets lost.
#[derive(Debug)]
struct Link {
    hierarchy: Hierarchy,
    inbox: VecDeque<ToXr>,
    /// Frames whose (first) acknowledgement is lost.
    lose_acks: BTreeSet<u64>,
    /// The frame indices xr sent, in order.
    sent: Vec<u64>,
    /// Ticks that passed with nothing to receive.
    ticks: u32,
}

impl Link {
    fn new(hierarchy: Hierarchy) -> Link {
        Link { hierarchy, inbox: VecDeque::new(), lose_acks: BTreeSet::new(), sent: Vec::new(), ticks: 0 }
    }

    /// The hierarchy handles a frame: it acknowledges the next one and publishes its state when
    /// it changed; a duplicate gets its state published.
    fn deliver(&mut self, msg: &FrameMsg) {
        self.sent.push(msg.frame_index);
        let seq = self.hierarchy.state.seq;
        match self.hierarchy.handle(msg) {
            Some(ack) => {
                if !self.lose_acks.remove(&ack.frame_index) {
                    self.inbox.push_back(ToXr::Ack(Box::new(ack)));
                }
                if self.hierarchy.state.seq != seq || self.hierarchy.finished {
                    self.inbox.push_back(ToXr::State(self.hierarchy.header()));
                }
            }
            None => self.inbox.push_back(ToXr::State(self.hierarchy.header())),
        }
    }

    /// A (re)started hierarchy publishes its state; messages in flight are lost.
    fn start(&mut self) {
        self.inbox.clear();
        self.inbox.push_back(ToXr::State(self.hierarchy.header()));
    }
}

/// Runs the client until the session is finished (`true`) or `stop` holds (`false`).
fn run(client: &mut LockstepClient, link: &mut Link, stop: impl Fn(&Link) -> bool) -> Result<bool, LockstepError> {
    for _ in 0..10_000 {
        if stop(link) {
            return Ok(false);
        }
        let reply = match link.inbox.pop_front() {
            Some(ToXr::Ack(ack)) => client.on_ack(&ack)?,
            Some(ToXr::State(h)) => client.on_state(&h)?,
            None => {
                link.ticks += 1;
                client.on_tick()?
            }
        };
        match reply {
            Reply::Send(msg) => link.deliver(&msg),
            Reply::Finished => return Ok(true),
            Reply::Wait => {}
        }
    }
    panic!("the session does not end: sent {:?}", link.sent);
}

/// The hierarchy's state at the end of an undisturbed session, and its frame count.
fn reference(script: &Script) -> (String, u64) {
    let mut link = Link::new(Hierarchy::new(script));
    link.start();
    assert!(run(&mut client(script), &mut link, |_| false).unwrap());
    assert_eq!(link.ticks, 0, "an undisturbed session needs no resend");
    assert_eq!(link.sent, (1..=link.sent.len() as u64).collect::<Vec<_>>(), "each frame once, in order");
    (link.hierarchy.state.hash_hex(), link.sent.len() as u64)
}

/// The first frame after `from` that changes nothing (commands none or refused).
fn quiet_frame(script: &Script, from: u64) -> u64 {
    let mut link = Link::new(Hierarchy::new(script));
    link.start();
    let mut c = client(script);
    run(&mut c, &mut link, |l| l.hierarchy.frames >= from).unwrap();
    loop {
        let seq = link.hierarchy.state.seq;
        let frames = link.hierarchy.frames;
        assert!(!run(&mut c, &mut link, |l| l.hierarchy.frames > frames).unwrap());
        if link.hierarchy.state.seq == seq {
            return link.hierarchy.frames;
        }
    }
}

#[test]
fn a_lost_ack_of_a_quiet_frame_is_recovered_by_sending_the_frame_again() {
    let script = script();
    let (hash, frames) = reference(&script);
    let lost = quiet_frame(&script, 5);
    let mut link = Link::new(Hierarchy::new(&script));
    link.lose_acks.insert(lost);
    link.start();
    assert!(run(&mut client(&script), &mut link, |_| false).unwrap());
    assert_eq!(link.ticks, RESEND_TICKS, "sent again after {RESEND_TICKS} ticks");
    assert_eq!(link.sent.iter().filter(|&&f| f == lost).count(), 2, "frame {lost} sent twice");
    assert_eq!(link.hierarchy.state.hash_hex(), hash);
    assert_eq!(link.hierarchy.frames, frames - 1, "every frame journaled once (END is no frame)");
}

#[test]
fn a_lost_ack_of_an_edit_is_recovered_from_the_published_state() {
    let script = script();
    let (hash, _) = reference(&script);
    // the first frame with an accepted edit
    let mut probe = Link::new(Hierarchy::new(&script));
    probe.start();
    run(&mut client(&script), &mut probe, |l| l.hierarchy.state.seq > 0).unwrap();
    let edit = probe.hierarchy.frames;
    let mut link = Link::new(Hierarchy::new(&script));
    link.lose_acks.insert(edit);
    link.start();
    assert!(run(&mut client(&script), &mut link, |_| false).unwrap());
    assert_eq!(link.ticks, 0, "the published state resynchronises at once");
    assert_eq!(link.sent.iter().filter(|&&f| f == edit).count(), 1, "frame {edit} is not sent again");
    assert_eq!(link.hierarchy.state.hash_hex(), hash);
}

#[test]
fn a_restarted_hierarchy_gets_the_frames_its_journal_lacks() {
    let script = script();
    let (hash, frames) = reference(&script);
    let mut link = Link::new(Hierarchy::new(&script));
    link.start();
    let mut c = client(&script);
    assert!(!run(&mut c, &mut link, |l| l.hierarchy.frames >= 20 && l.hierarchy.state.seq > 0).unwrap());
    let at = link.hierarchy.frames;
    // the hierarchy resumes its journal as another instance; an acknowledgement of the old
    // instance arrives late and is ignored
    let stale = EditAckMsg { epoch: 1, frame_index: at + 1, ..EditAckMsg::default() };
    link.hierarchy.epoch = 2;
    link.start();
    link.inbox.push_back(ToXr::Ack(Box::new(stale)));
    let before = link.sent.len();
    assert!(run(&mut c, &mut link, |_| false).unwrap());
    assert_eq!(c.epoch(), Some(2));
    assert_eq!(link.sent[before], at + 1, "goes on with the first frame the journal lacks");
    assert_eq!(link.ticks, 0, "the new instance's state resynchronises at once");
    assert_eq!(link.hierarchy.state.hash_hex(), hash);
    assert_eq!(link.hierarchy.frames, frames - 1);
}

#[test]
fn a_restarted_xr_fast_forwards_to_the_journal_and_goes_on() {
    let script = script();
    let (hash, frames) = reference(&script);
    let mut link = Link::new(Hierarchy::new(&script));
    link.start();
    assert!(!run(&mut client(&script), &mut link, |l| l.hierarchy.frames >= 20 && l.hierarchy.state.seq > 0).unwrap());
    let at = link.hierarchy.frames;
    // xr restarts: a new client, the old one's messages lost; the hierarchy's state is published
    link.start();
    let before = link.sent.len();
    let mut c = client(&script);
    assert!(run(&mut c, &mut link, |_| false).unwrap());
    assert_eq!(c.epoch(), Some(1));
    assert_eq!(link.sent[before], at + 1, "frames 1..={at} are not sent again");
    assert_eq!(link.ticks, 0);
    assert_eq!(link.hierarchy.state.hash_hex(), hash);
    assert_eq!(link.hierarchy.frames, frames - 1);
}

#[test]
fn a_journal_state_that_differs_from_the_script_stops_the_session() {
    let script = script();
    let mut link = Link::new(Hierarchy::new(&script));
    link.start();
    let mut c = client(&script);
    assert!(!run(&mut c, &mut link, |l| l.hierarchy.frames >= 20 && l.hierarchy.state.seq > 0).unwrap());
    let at = link.hierarchy.frames;
    // a restarted hierarchy publishes a state that is not the one the script reaches
    let mut h = Hierarchy { epoch: 2, ..link.hierarchy.clone() }.header();
    h.state_hash = HashText::lossy(&"0".repeat(64));
    match c.on_state(&h) {
        Err(LockstepError::Diverged { frames, journal, local }) => {
            assert_eq!(frames, at);
            assert_eq!(journal.as_deref(), Some("0".repeat(64).as_str()));
            assert_eq!(local, link.hierarchy.state.hash_hex());
        }
        other => panic!("expected a divergence, got {other:?}"),
    }
}

#[test]
fn an_acknowledgement_with_another_hash_stops_the_session() {
    let script = script();
    let mut link = Link::new(Hierarchy::new(&script));
    link.start();
    let mut c = client(&script);
    assert!(!run(&mut c, &mut link, |l| l.inbox.iter().any(|m| matches!(m, ToXr::Ack(_)))).unwrap());
    let Some(ToXr::Ack(mut ack)) = link.inbox.pop_front() else { panic!("an acknowledgement first") };
    ack.state_hash = HashText::lossy(&"0".repeat(64));
    match c.on_ack(&ack) {
        Err(LockstepError::Source(SourceError::Diverged { frame, reason })) => {
            assert_eq!(frame, ack.frame_index);
            assert_eq!(reason, "state hash");
        }
        other => panic!("expected a divergence, got {other:?}"),
    }
}

#[test]
fn a_live_session_cannot_resume_after_a_restart() {
    let script = script();
    let padding = scene_padding(&script.scene, &PaddingOverrides::default());
    let source = crate::source::LockstepSource::try_new(&script, GrammarSettings::default(), padding).unwrap();
    let mut c = LockstepClient::live(source);
    let mut h = Hierarchy::new(&script);
    assert!(matches!(c.on_state(&h.header()).unwrap(), Reply::Send(_)), "a fresh journal: the first frame");
    h.epoch = 2;
    assert!(matches!(c.on_state(&h.header()), Err(LockstepError::LiveRestart)));
}
