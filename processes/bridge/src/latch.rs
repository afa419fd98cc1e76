//! What the sending side keeps to send again when the peer bridge (re)appears (pure): the
//! latest message of each service, as the service's history keeps it for a late joiner
//! locally, and the journal events as deep as their local history. Zenoh drops what is
//! published while no peer is connected; the lockstep protocol asks again for what it
//! misses (xr repeats an unanswered frame, the hierarchy answers a repeated one with its
//! state), and the latches give a peer that comes back what a late joiner gets locally.

use std::collections::{BTreeMap, VecDeque};

use tandem_ipc_types::port::{EVENT_QUEUE, HISTORY};
use tandem_ipc_types::Topic;

/// How many messages of `topic` are kept: the service's local history (the simulator's states
/// are a stream for live viewing, not state: none).
pub fn depth(topic: Topic) -> usize {
    match topic {
        Topic::Events => EVENT_QUEUE,
        Topic::Sim => 0,
        _ => HISTORY,
    }
}

/// The kept messages, by topic.
#[derive(Debug, Default)]
pub struct Latches {
    kept: BTreeMap<Topic, VecDeque<Vec<u8>>>,
}

impl Latches {
    /// Keeps `message` of `topic`, dropping the oldest beyond its depth.
    pub fn keep(&mut self, topic: Topic, message: &[u8]) {
        let depth = depth(topic);
        if depth == 0 {
            return;
        }
        let q = self.kept.entry(topic).or_default();
        q.push_back(message.to_vec());
        while q.len() > depth {
            q.pop_front();
        }
    }

    /// Every kept message, oldest first within a topic, topics in their order.
    pub fn all(&self) -> impl Iterator<Item = (Topic, &[u8])> {
        self.kept.iter().flat_map(|(t, q)| q.iter().map(move |m| (*t, m.as_slice())))
    }

    /// How many messages are kept.
    pub fn len(&self) -> usize {
        self.kept.values().map(VecDeque::len).sum()
    }

    /// Whether nothing is kept.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_latest_state_and_every_recent_event_are_kept_and_no_sim_state() {
        let mut l = Latches::default();
        for i in 0u8..3 {
            l.keep(Topic::State, &[i]);
            l.keep(Topic::Sim, &[i]);
        }
        for i in 0..(EVENT_QUEUE + 5) {
            l.keep(Topic::Events, &(i as u32).to_le_bytes());
        }
        let events: Vec<_> = l.all().filter(|(t, _)| *t == Topic::Events).map(|(_, m)| m.to_vec()).collect();
        assert_eq!(events.len(), EVENT_QUEUE);
        assert_eq!(events[0], 5u32.to_le_bytes().to_vec());
        assert_eq!(l.all().filter(|(t, _)| *t == Topic::State).map(|(_, m)| m.to_vec()).collect::<Vec<_>>(), vec![vec![2u8]]);
        assert_eq!(l.all().filter(|(t, _)| *t == Topic::Sim).count(), 0);
        assert_eq!(l.len(), EVENT_QUEUE + 1);
    }
}
