//! Opening services and ports with the layout check, and moving JSON payloads. Every
//! publish-subscribe topic has an event service of the same name that wakes its readers.

use std::collections::BTreeMap;
use std::fmt::Debug;

use iceoryx2::node::Node;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::{AllocationStrategy, ZeroCopySend};
use iceoryx2::service::port_factory::publish_subscribe::PortFactory;
use serde::{Deserialize, Serialize};

use crate::service::{layout_verifier, IpcError, Services, Topic};

/// The iceoryx2 service kind used across processes (shared memory).
pub type Ipc = iceoryx2::service::ipc::Service;

/// How many samples a late joiner gets on connecting (the latest state, scene, …).
pub const HISTORY: usize = 1;
/// Slots in each subscriber's queue.
pub const BUFFER: usize = 16;
/// Slots in each subscriber's queue of a fixed-size topic (frames, acknowledgements): deep
/// enough that a subscriber which is not the lockstep peer (tandem-viz) keeps every
/// acknowledgement while a scripted source runs far faster than 90 Hz.
pub const FIXED_BUFFER: usize = 128;
/// The first payload size reserved for JSON topics; it grows in powers of two.
pub const INITIAL_JSON_BYTES: usize = 1 << 16;
/// Queue depth and history of the journal-event topic ([`Topic::Events`]): every subscriber
/// keeps this many events it has not read yet, and a late joiner gets the latest this many.
/// Events are human edits (a few per second at most), so an observer loses one only if it
/// stalls for this many edits; it then sees the gap in the seqs.
pub const EVENT_QUEUE: usize = 512;
/// The first payload size reserved for one event (it grows in powers of two).
const INITIAL_EVENT_BYTES: usize = 1 << 11;
/// Subscribers of the journal-event topic at most (viz, the supervisor, tools).
const EVENT_SUBSCRIBERS: usize = 4;

/// Queue depth of the simulator-state topic ([`Topic::Sim`]): the simulator runs far faster
/// than real time and publishes a state every few milliseconds of simulated time, in a burst
/// that a subscriber logging each one (tandem-viz) falls behind; this many states (a plan of
/// about 30 s at 60 states per simulated second) wait in its queue instead of being dropped.
pub const SIM_STATE_QUEUE: usize = 2048;
/// Subscribers of the simulator-state topic at most (viz, the supervisor, tools).
const SIM_STATE_SUBSCRIBERS: usize = 4;
/// The first number of objects reserved in a simulator-state sample (it grows in powers of two).
const INITIAL_SIM_OBJECTS: usize = 64;

/// The first number of items reserved in a hierarchy-state sample (it grows in powers of two;
/// the gear train with a full undo history is a few hundred).
const INITIAL_STATE_ITEMS: usize = 1024;

/// How a slice topic is set up: every per-topic setting in one place.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct SliceSettings {
    /// Slots in each subscriber's queue.
    queue: usize,
    /// Subscribers at most.
    subscribers: usize,
    /// The first slice length a publisher reserves (it grows in powers of two).
    initial_len: usize,
}

/// The settings of a slice topic: the simulator's states queue deeply and start small (a few
/// objects), the rest (JSON payloads, hull sets) queue [`BUFFER`] deep and start at
/// [`INITIAL_JSON_BYTES`].
fn slice_settings(topic: Topic) -> SliceSettings {
    match topic {
        Topic::Sim => SliceSettings { queue: SIM_STATE_QUEUE, subscribers: SIM_STATE_SUBSCRIBERS, initial_len: INITIAL_SIM_OBJECTS },
        Topic::State => SliceSettings { queue: BUFFER, subscribers: 16, initial_len: INITIAL_STATE_ITEMS },
        _ => SliceSettings { queue: BUFFER, subscribers: 16, initial_len: INITIAL_JSON_BYTES },
    }
}

/// The scene and journal settings of a session, as xr hands them to the hierarchy.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SessionSpec {
    /// The scene's canonical JSON.
    pub scene_json: String,
    /// The frame channel's JSON schema.
    pub frame_schema: Option<String>,
    /// Settings recorded in the journal's metadata.
    pub extra_metadata: BTreeMap<String, String>,
}

/// A topic whose payload is a byte slice (JSON) after a `#[repr(C)]` header `H`.
pub fn json_topic<H: Debug + ZeroCopySend + Default + 'static + Copy>(
    node: &Node<Ipc>,
    services: &Services,
    topic: Topic,
) -> Result<PortFactory<Ipc, [u8], H>, IpcError> {
    node.service_builder(&services.name(topic)?)
        .publish_subscribe::<[u8]>()
        .user_header::<H>()
        .history_size(HISTORY)
        .subscriber_max_buffer_size(BUFFER)
        .max_publishers(4)
        .max_subscribers(16)
        .open_or_create_with_attributes(&layout_verifier()?)
        .map_err(|e| IpcError::open(&services.text(topic), e))
}

/// A topic whose payload is a slice of `T` after a `#[repr(C)]` header `H`.
pub fn slice_topic<T: Debug + ZeroCopySend + Copy + 'static, H: Debug + ZeroCopySend + Default + 'static + Copy>(
    node: &Node<Ipc>,
    services: &Services,
    topic: Topic,
) -> Result<PortFactory<Ipc, [T], H>, IpcError> {
    let settings = slice_settings(topic);
    node.service_builder(&services.name(topic)?)
        .publish_subscribe::<[T]>()
        .user_header::<H>()
        .history_size(HISTORY)
        .subscriber_max_buffer_size(settings.queue)
        .max_publishers(4)
        .max_subscribers(settings.subscribers)
        .open_or_create_with_attributes(&layout_verifier()?)
        .map_err(|e| IpcError::open(&services.text(topic), e))
}

/// The journal-event topic: JSON after a header, like [`json_topic`], but with a deep queue and
/// history ([`EVENT_QUEUE`]) so that no event is dropped for a subscriber that falls behind.
pub fn event_topic<H: Debug + ZeroCopySend + Default + 'static + Copy>(
    node: &Node<Ipc>,
    services: &Services,
) -> Result<PortFactory<Ipc, [u8], H>, IpcError> {
    let topic = Topic::Events;
    node.service_builder(&services.name(topic)?)
        .publish_subscribe::<[u8]>()
        .user_header::<H>()
        .history_size(EVENT_QUEUE)
        .subscriber_max_buffer_size(EVENT_QUEUE)
        .max_publishers(2)
        .max_subscribers(EVENT_SUBSCRIBERS)
        .open_or_create_with_attributes(&layout_verifier()?)
        .map_err(|e| IpcError::open(&services.text(topic), e))
}

/// Opens the journal-event outlet (the hierarchy's).
pub fn event_outlet<H: Debug + ZeroCopySend + Default + 'static + Copy>(
    node: &Node<Ipc>,
    services: &Services,
) -> Result<JsonOutlet<H>, IpcError> {
    let topic = Topic::Events;
    let publisher = event_topic::<H>(node, services)?
        .publisher_builder()
        .initial_max_slice_len(INITIAL_EVENT_BYTES)
        .allocation_strategy(AllocationStrategy::PowerOfTwo)
        .create()
        .map_err(|e| IpcError::other(format!("publishing on {}", services.text(topic)), e))?;
    Ok(SliceOutlet { publisher, notifier: notifier(node, services, topic)? })
}

/// Opens a journal-event inlet.
pub fn event_inlet<H: Debug + ZeroCopySend + Default + 'static + Copy>(
    node: &Node<Ipc>,
    services: &Services,
) -> Result<JsonInlet<H>, IpcError> {
    let topic = Topic::Events;
    let subscriber = event_topic::<H>(node, services)?
        .subscriber_builder()
        .create()
        .map_err(|e| IpcError::other(format!("subscribing to {}", services.text(topic)), e))?;
    Ok(SliceInlet { subscriber, listener: listener(node, services, topic)? })
}

/// A topic with one fixed-size `#[repr(C)]` message.
pub fn fixed_topic<T: Debug + ZeroCopySend + 'static>(
    node: &Node<Ipc>,
    services: &Services,
    topic: Topic,
) -> Result<PortFactory<Ipc, T, ()>, IpcError> {
    node.service_builder(&services.name(topic)?)
        .publish_subscribe::<T>()
        .history_size(HISTORY)
        .subscriber_max_buffer_size(FIXED_BUFFER)
        .max_publishers(4)
        .max_subscribers(16)
        .open_or_create_with_attributes(&layout_verifier()?)
        .map_err(|e| IpcError::open(&services.text(topic), e))
}

/// The event service that wakes a topic's readers.
pub fn wake_topic(
    node: &Node<Ipc>,
    services: &Services,
    topic: Topic,
) -> Result<iceoryx2::service::port_factory::event::PortFactory<Ipc>, IpcError> {
    node.service_builder(&services.name(topic)?)
        .event()
        .max_notifiers(16)
        .max_listeners(16)
        .open_or_create_with_attributes(&layout_verifier()?)
        .map_err(|e| IpcError::open(&services.text(topic), e))
}

/// A publisher of fixed-size messages and the notifier that wakes its subscribers.
#[derive(Debug)]
pub struct Outlet<T: Debug + ZeroCopySend + 'static, H: Debug + ZeroCopySend + Default + 'static> {
    /// The publisher.
    pub publisher: Publisher<Ipc, T, H>,
    /// The wake-up.
    pub notifier: Notifier<Ipc>,
}

/// A publisher of slices after a header, and the notifier that wakes its subscribers.
#[derive(Debug)]
pub struct SliceOutlet<T: Debug + ZeroCopySend + Copy + 'static, H: Debug + ZeroCopySend + Default + 'static> {
    /// The publisher.
    pub publisher: Publisher<Ipc, [T], H>,
    /// The wake-up.
    pub notifier: Notifier<Ipc>,
}

/// A subscriber of fixed-size messages and the listener its publishers wake.
#[derive(Debug)]
pub struct Inlet<T: Debug + ZeroCopySend + 'static, H: Debug + ZeroCopySend + Default + 'static> {
    /// The subscriber.
    pub subscriber: Subscriber<Ipc, T, H>,
    /// The wake-up.
    pub listener: Listener<Ipc>,
}

/// A subscriber of slices after a header, and the listener its publishers wake.
#[derive(Debug)]
pub struct SliceInlet<T: Debug + ZeroCopySend + Copy + 'static, H: Debug + ZeroCopySend + Default + 'static> {
    /// The subscriber.
    pub subscriber: Subscriber<Ipc, [T], H>,
    /// The wake-up.
    pub listener: Listener<Ipc>,
}

/// A JSON outlet.
pub type JsonOutlet<H> = SliceOutlet<u8, H>;
/// A JSON inlet.
pub type JsonInlet<H> = SliceInlet<u8, H>;

/// Opens a JSON outlet.
pub fn json_outlet<H: Debug + ZeroCopySend + Default + 'static + Copy>(
    node: &Node<Ipc>,
    services: &Services,
    topic: Topic,
) -> Result<JsonOutlet<H>, IpcError> {
    slice_outlet::<u8, H>(node, services, topic)
}

/// Opens a slice outlet.
pub fn slice_outlet<T: Debug + ZeroCopySend + Copy + 'static, H: Debug + ZeroCopySend + Default + 'static + Copy>(
    node: &Node<Ipc>,
    services: &Services,
    topic: Topic,
) -> Result<SliceOutlet<T, H>, IpcError> {
    let publisher = slice_topic::<T, H>(node, services, topic)?
        .publisher_builder()
        .initial_max_slice_len(slice_settings(topic).initial_len)
        .allocation_strategy(AllocationStrategy::PowerOfTwo)
        .create()
        .map_err(|e| IpcError::other(format!("publishing on {}", services.text(topic)), e))?;
    let notifier = notifier(node, services, topic)?;
    Ok(SliceOutlet { publisher, notifier })
}

/// Opens a JSON inlet.
pub fn json_inlet<H: Debug + ZeroCopySend + Default + 'static + Copy>(
    node: &Node<Ipc>,
    services: &Services,
    topic: Topic,
) -> Result<JsonInlet<H>, IpcError> {
    slice_inlet::<u8, H>(node, services, topic)
}

/// Opens a slice inlet.
pub fn slice_inlet<T: Debug + ZeroCopySend + Copy + 'static, H: Debug + ZeroCopySend + Default + 'static + Copy>(
    node: &Node<Ipc>,
    services: &Services,
    topic: Topic,
) -> Result<SliceInlet<T, H>, IpcError> {
    let subscriber = slice_topic::<T, H>(node, services, topic)?
        .subscriber_builder()
        .create()
        .map_err(|e| IpcError::other(format!("subscribing to {}", services.text(topic)), e))?;
    Ok(SliceInlet { subscriber, listener: listener(node, services, topic)? })
}

/// Opens a fixed-size outlet.
pub fn fixed_outlet<T: Debug + ZeroCopySend + 'static>(
    node: &Node<Ipc>,
    services: &Services,
    topic: Topic,
) -> Result<Outlet<T, ()>, IpcError> {
    let publisher = fixed_topic::<T>(node, services, topic)?
        .publisher_builder()
        .create()
        .map_err(|e| IpcError::other(format!("publishing on {}", services.text(topic)), e))?;
    Ok(Outlet { publisher, notifier: notifier(node, services, topic)? })
}

/// Opens a fixed-size inlet.
pub fn fixed_inlet<T: Debug + ZeroCopySend + 'static>(
    node: &Node<Ipc>,
    services: &Services,
    topic: Topic,
) -> Result<Inlet<T, ()>, IpcError> {
    let subscriber = fixed_topic::<T>(node, services, topic)?
        .subscriber_builder()
        .create()
        .map_err(|e| IpcError::other(format!("subscribing to {}", services.text(topic)), e))?;
    Ok(Inlet { subscriber, listener: listener(node, services, topic)? })
}

fn notifier(node: &Node<Ipc>, services: &Services, topic: Topic) -> Result<Notifier<Ipc>, IpcError> {
    wake_topic(node, services, topic)?
        .notifier_builder()
        .create()
        .map_err(|e| IpcError::other(format!("notifying on {}", services.text(topic)), e))
}

fn listener(node: &Node<Ipc>, services: &Services, topic: Topic) -> Result<Listener<Ipc>, IpcError> {
    wake_topic(node, services, topic)?
        .listener_builder()
        .create()
        .map_err(|e| IpcError::other(format!("listening on {}", services.text(topic)), e))
}

impl<T: Debug + ZeroCopySend + Copy + 'static, H: Debug + ZeroCopySend + Default + 'static + Copy> SliceOutlet<T, H> {
    /// Sends `header` and `items`, then wakes the readers.
    pub fn send_slice(&self, header: H, items: &[T]) -> Result<(), IpcError> {
        let mut sample =
            self.publisher.loan_slice_uninit(items.len()).map_err(|e| IpcError::other("loaning a sample", e))?;
        *sample.user_header_mut() = header;
        let sample = sample.write_from_slice(items);
        sample.send().map_err(|e| IpcError::other("sending a sample", e))?;
        wake(&self.notifier)
    }

    /// Connects late joiners (they get the history).
    pub fn refresh(&self) -> Result<(), IpcError> {
        use iceoryx2::port::update_connections::UpdateConnections;
        self.publisher.update_connections().map_err(|e| IpcError::other("connecting late joiners", e))
    }
}

impl<H: Debug + ZeroCopySend + Default + 'static + Copy> SliceOutlet<u8, H> {
    /// Sends `header` and `bytes`, then wakes the readers.
    pub fn send_bytes(&self, header: H, bytes: &[u8]) -> Result<(), IpcError> {
        self.send_slice(header, bytes)
    }
}

impl<T: Debug + ZeroCopySend + 'static, H: Debug + ZeroCopySend + Default + 'static> Outlet<T, H> {
    /// Sends one message, then wakes the readers.
    pub fn send_value(&self, value: T) -> Result<(), IpcError> {
        self.publisher.send_copy(value).map_err(|e| IpcError::other("sending a sample", e))?;
        wake(&self.notifier)
    }

    /// Connects late joiners (they get the history).
    pub fn refresh(&self) -> Result<(), IpcError> {
        use iceoryx2::port::update_connections::UpdateConnections;
        self.publisher.update_connections().map_err(|e| IpcError::other("connecting late joiners", e))
    }
}

fn wake(n: &Notifier<Ipc>) -> Result<(), IpcError> {
    n.notify().map(|_| ()).map_err(|e| IpcError::other("waking the readers", e))
}

fn drain(l: &Listener<Ipc>) -> Result<(), IpcError> {
    l.try_wait(|_| {}).map(|_| ()).map_err(|e| IpcError::other("reading wake-ups", e))
}

impl<T: Debug + ZeroCopySend + 'static, H: Debug + ZeroCopySend + Default + 'static> Inlet<T, H> {
    /// Consumes pending wake-ups (call after the wait set woke on this listener).
    pub fn drain_wakeups(&self) -> Result<(), IpcError> {
        drain(&self.listener)
    }
}

impl<T: Debug + ZeroCopySend + Copy + 'static, H: Debug + ZeroCopySend + Default + 'static> SliceInlet<T, H> {
    /// Consumes pending wake-ups (call after the wait set woke on this listener).
    pub fn drain_wakeups(&self) -> Result<(), IpcError> {
        drain(&self.listener)
    }
}
