//! The link's status as this host's processes see it (pure): the peer bridge's liveliness
//! coming and going, turned into the [`LinkStatusMsg`]s the bridge publishes locally on
//! `bridge/link`: at once on every change, and once a second between changes.

use std::time::{Duration, Instant};

use tandem_ipc_types::{LinkStatusMsg, LAYOUT_VERSION};

use crate::config::Role;

/// How often the status is published again while nothing changes.
pub const REPEAT: Duration = Duration::from_secs(1);

/// The link's state and when this bridge last said it.
#[derive(Clone, Debug)]
pub struct LinkTracker {
    peer: Role,
    up: bool,
    downs: u64,
    since: Instant,
    said: Option<Instant>,
    changed: bool,
}

impl LinkTracker {
    /// Not connected yet, since `now`; `peer` is the other host's role.
    pub fn new(peer: Role, now: Instant) -> LinkTracker {
        LinkTracker { peer, up: false, downs: 0, since: now, said: None, changed: true }
    }

    /// The peer's bridge appeared (`up`) or went away at `now`.
    pub fn set(&mut self, up: bool, now: Instant) {
        if up == self.up {
            return;
        }
        if !up {
            self.downs += 1;
        }
        self.up = up;
        self.since = now;
        self.changed = true;
    }

    /// Whether the peer's bridge is connected.
    pub fn is_up(&self) -> bool {
        self.up
    }

    /// The message to publish at `now`, if one is due (a change, or [`REPEAT`] since the last).
    pub fn due(&mut self, now: Instant) -> Option<LinkStatusMsg> {
        let repeat = self.said.is_none_or(|t| now.duration_since(t) >= REPEAT);
        if !(self.changed || repeat) {
            return None;
        }
        self.changed = false;
        self.said = Some(now);
        Some(LinkStatusMsg {
            layout_version: LAYOUT_VERSION,
            up: u32::from(self.up),
            peer: match self.peer {
                Role::Xr => LinkStatusMsg::PEER_XR,
                Role::Robot => LinkStatusMsg::PEER_ROBOT,
            },
            downs: self.downs,
            for_ms: now.duration_since(self.since).as_millis() as u64,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_change_is_said_at_once_and_the_state_once_a_second() {
        let t0 = Instant::now();
        let mut t = LinkTracker::new(Role::Robot, t0);
        let first = t.due(t0).expect("the first status");
        assert_eq!((first.up, first.peer, first.downs), (0, LinkStatusMsg::PEER_ROBOT, 0));
        assert_eq!(first.peer_name(), "robot");
        assert!(t.due(t0 + Duration::from_millis(500)).is_none(), "nothing changed within a second");
        t.set(true, t0 + Duration::from_millis(600));
        let up = t.due(t0 + Duration::from_millis(600)).expect("a change is said at once");
        assert_eq!((up.up, up.downs, up.for_ms), (1, 0, 0));
        let again = t.due(t0 + Duration::from_millis(1700)).expect("once a second");
        assert_eq!((again.up, again.for_ms), (1, 1100));
        t.set(true, t0 + Duration::from_millis(1800));
        assert!(t.due(t0 + Duration::from_millis(1800)).is_none(), "the same state again is no change");
        t.set(false, t0 + Duration::from_millis(2000));
        let down = t.due(t0 + Duration::from_millis(2000)).expect("down at once");
        assert_eq!((down.up, down.downs), (0, 1));
        t.set(true, t0 + Duration::from_millis(5000));
        t.set(false, t0 + Duration::from_millis(5100));
        assert_eq!(t.due(t0 + Duration::from_millis(5100)).map(|m| m.downs), Some(2));
    }
}
