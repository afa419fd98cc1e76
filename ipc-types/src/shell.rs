//! The shell kit: what every process binary does around its core. One node and the session's
//! services, inlets and outlets opened on them, one wait set over the inlets' wake-ups and a
//! tick, and the loop that runs until SIGINT or SIGTERM (or the step fails, or says it is done).
//! A process's `main.rs` then holds only its own decisions' wiring: what it reads, what it
//! hands its core, what it publishes.

use std::fmt::Debug;
use std::time::Duration;

use iceoryx2::node::Node;
use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::{WaitSetBuilder, ZeroCopySend};
use iceoryx2::waitset::WaitSetRunResult;

use crate::port::{
    fixed_inlet, fixed_outlet, json_inlet, json_outlet, slice_inlet, slice_outlet, Inlet, Ipc, JsonInlet, JsonOutlet,
    Outlet, SliceInlet, SliceOutlet,
};
use crate::runtime::run_wait_set_until;
use crate::{IpcError, Services, Topic};

/// An inlet whose wake-ups the shell waits on.
pub trait Wakeable {
    /// The listener its publishers wake.
    fn listener(&self) -> &Listener<Ipc>;
}

impl<T: Debug + ZeroCopySend + 'static, H: Debug + ZeroCopySend + Default + 'static> Wakeable for Inlet<T, H> {
    fn listener(&self) -> &Listener<Ipc> {
        &self.listener
    }
}

impl<T: Debug + ZeroCopySend + Copy + 'static, H: Debug + ZeroCopySend + Default + 'static> Wakeable for SliceInlet<T, H> {
    fn listener(&self) -> &Listener<Ipc> {
        &self.listener
    }
}

/// What woke the loop. The wake-ups of the inlets that fired are consumed already; the step
/// receives from its inlets whatever woke it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Wake {
    /// The tick fired (periodic work: connecting late joiners, supervision, status).
    pub tick: bool,
}

/// A process's node on the session's services.
#[derive(Debug)]
pub struct Shell {
    services: Services,
    node: Node<Ipc>,
}

impl Shell {
    /// Opens the node (iceoryx2's defaults, or `TANDEM_ICEORYX2_CONFIG`) for the session under
    /// `prefix`.
    pub fn open(prefix: &str) -> Result<Shell, IpcError> {
        Ok(Shell { services: Services::new(prefix)?, node: crate::node::create_node()? })
    }

    /// The session's service names.
    pub fn services(&self) -> &Services {
        &self.services
    }

    /// The node.
    pub fn node(&self) -> &Node<Ipc> {
        &self.node
    }

    /// Subscribes to a JSON topic.
    pub fn json_inlet<H: Debug + ZeroCopySend + Default + 'static + Copy>(&self, topic: Topic) -> Result<JsonInlet<H>, IpcError> {
        json_inlet(&self.node, &self.services, topic)
    }

    /// Subscribes to a slice topic.
    pub fn slice_inlet<T: Debug + ZeroCopySend + Copy + 'static, H: Debug + ZeroCopySend + Default + 'static + Copy>(
        &self,
        topic: Topic,
    ) -> Result<SliceInlet<T, H>, IpcError> {
        slice_inlet(&self.node, &self.services, topic)
    }

    /// Subscribes to a fixed-size topic.
    pub fn fixed_inlet<T: Debug + ZeroCopySend + 'static>(&self, topic: Topic) -> Result<Inlet<T, ()>, IpcError> {
        fixed_inlet(&self.node, &self.services, topic)
    }

    /// Publishes on a JSON topic.
    pub fn json_outlet<H: Debug + ZeroCopySend + Default + 'static + Copy>(&self, topic: Topic) -> Result<JsonOutlet<H>, IpcError> {
        json_outlet(&self.node, &self.services, topic)
    }

    /// Publishes on a slice topic.
    pub fn slice_outlet<T: Debug + ZeroCopySend + Copy + 'static, H: Debug + ZeroCopySend + Default + 'static + Copy>(
        &self,
        topic: Topic,
    ) -> Result<SliceOutlet<T, H>, IpcError> {
        slice_outlet(&self.node, &self.services, topic)
    }

    /// Publishes on a fixed-size topic.
    pub fn fixed_outlet<T: Debug + ZeroCopySend + 'static>(&self, topic: Topic) -> Result<Outlet<T, ()>, IpcError> {
        fixed_outlet(&self.node, &self.services, topic)
    }

    /// Runs `step` on every wake-up of `inlets` and on every `tick`, until SIGINT or SIGTERM,
    /// or until `step` fails (its error is returned). Returns why the wait set stopped.
    pub fn run<E: From<IpcError>>(
        &self,
        inlets: &[&dyn Wakeable],
        tick: Duration,
        mut step: impl FnMut(Wake) -> Result<(), E>,
    ) -> Result<WaitSetRunResult, E> {
        Ok(self.run_until(inlets, tick, |wake| step(wake).map(|()| false))?.unwrap_or(WaitSetRunResult::StopRequest))
    }

    /// [`Self::run`], but `step` may also end the loop by returning `Ok(true)` (its work is
    /// done): then the result is `None`; after a signal it is why the wait set stopped.
    pub fn run_until<E: From<IpcError>>(
        &self,
        inlets: &[&dyn Wakeable],
        tick: Duration,
        mut step: impl FnMut(Wake) -> Result<bool, E>,
    ) -> Result<Option<WaitSetRunResult>, E> {
        let attach = |e| IpcError::other("attaching to the wait set", e);
        let waitset = WaitSetBuilder::new().create::<Ipc>().map_err(|e| IpcError::other("creating the wait set", e))?;
        let mut guards = Vec::with_capacity(inlets.len());
        for inlet in inlets {
            guards.push(waitset.attach_notification(inlet.listener()).map_err(attach)?);
        }
        let ticker = waitset.attach_interval(tick).map_err(attach)?;
        run_wait_set_until(&waitset, |id| {
            for (inlet, guard) in inlets.iter().zip(&guards) {
                if id.has_event_from(guard) {
                    inlet.listener().try_wait(|_| {}).map_err(|e| IpcError::other("reading wake-ups", e))?;
                }
            }
            step(Wake { tick: id.has_event_from(&ticker) })
        })
    }
}
