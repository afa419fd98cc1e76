//! The link to the robot host, as tandem-xr sees it in a two-host session (pure): the bridge's
//! `bridge/link` statuses turned into what the person is told. While the link is down the
//! headset keeps drawing the last state and marks it ([`crate::render::push_link_down`]); on
//! one host there is no bridge, no status, and nothing is marked.

use tandem_ipc_types::LinkStatusMsg;

/// A change the person is told about.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum LinkChange {
    /// The link went down (or was not up when the first status came).
    Down {
        /// The other host (`robot`).
        peer: &'static str,
        /// How many times it went down so far.
        downs: u64,
    },
    /// The link is up again (or for the first time).
    Up {
        /// The other host.
        peer: &'static str,
        /// How many times it went down before.
        downs: u64,
    },
}

/// What tandem-xr knows of the link: nothing yet (one host, or no status so far), up, or down.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct LinkView {
    known: Option<bool>,
}

impl LinkView {
    /// Takes a status; returns the change it makes, if any.
    pub fn update(&mut self, status: &LinkStatusMsg) -> Option<LinkChange> {
        let up = status.up != 0;
        if self.known == Some(up) {
            return None;
        }
        self.known = Some(up);
        let (peer, downs) = (status.peer_name(), status.downs);
        Some(if up { LinkChange::Up { peer, downs } } else { LinkChange::Down { peer, downs } })
    }

    /// Whether the headset should mark the drawn state as the last one before the link went
    /// down (only once a bridge has said so).
    pub fn is_down(&self) -> bool {
        self.known == Some(false)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn status(up: u32, downs: u64) -> LinkStatusMsg {
        LinkStatusMsg { up, peer: LinkStatusMsg::PEER_ROBOT, downs, ..LinkStatusMsg::default() }
    }

    #[test]
    fn only_a_change_is_told_and_nothing_is_marked_without_a_bridge() {
        let mut v = LinkView::default();
        assert!(!v.is_down(), "one host: no status, nothing marked");
        assert_eq!(v.update(&status(0, 0)), Some(LinkChange::Down { peer: "robot", downs: 0 }));
        assert!(v.is_down());
        assert_eq!(v.update(&status(0, 0)), None, "the same state once a second is no change");
        assert_eq!(v.update(&status(1, 0)), Some(LinkChange::Up { peer: "robot", downs: 0 }));
        assert!(!v.is_down());
        assert_eq!(v.update(&status(0, 1)), Some(LinkChange::Down { peer: "robot", downs: 1 }));
        assert_eq!(v.update(&status(1, 1)), Some(LinkChange::Up { peer: "robot", downs: 1 }));
    }
}
