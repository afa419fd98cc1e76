//! The bridge's local side: one iceoryx2 reader per service it sends, one writer per service it
//! receives, opened with the same message types, queue settings and layout attribute as the
//! processes' own ports (`tandem_ipc_types::port`), so that a process cannot tell a bridged
//! peer from a local one.

use std::fmt::Debug;

use iceoryx2::node::Node;
use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::ZeroCopySend;
use tandem_ipc_types::port::{
    event_inlet, event_outlet, fixed_inlet, fixed_outlet, slice_inlet, slice_outlet, Inlet, Outlet, SliceInlet, SliceOutlet,
};
use tandem_ipc_types::{
    AssemblySpecHeader, EditAckMsg, EventHeader, FrameMsg, HullItem, HullSetHeader, Ipc, IpcError, ObjectPoseWire, PlanHeader,
    SceneHeader, Services, SessionHeader, SimReportHeader, SimStateHeader, StateHeader, StateItem, TargetsHeader, Topic, VizStatusMsg,
    LinkStatusMsg,
};

use crate::codec::{from_bytes, get_slice, put_slice, to_bytes, CodecError, Reader, Wire};

/// What went wrong on the local side.
#[derive(Debug, thiserror::Error)]
pub enum LocalError {
    /// iceoryx2.
    #[error(transparent)]
    Ipc(#[from] IpcError),
    /// A body from the peer does not decode.
    #[error(transparent)]
    Codec(#[from] CodecError),
}

/// Reads one local service and encodes its samples for the link.
pub trait LocalReader {
    /// The topic.
    fn topic(&self) -> Topic;
    /// The message types of the topic (checked by the receiving bridge).
    fn types(&self) -> String;
    /// The listener the publishers wake.
    fn listener(&self) -> &Listener<Ipc>;
    /// The next sample, encoded, if any.
    fn next_body(&self) -> Result<Option<Vec<u8>>, LocalError>;
}

/// Publishes bodies from the link on one local service.
pub trait LocalWriter {
    /// The topic.
    fn topic(&self) -> Topic;
    /// The message types of the topic.
    fn types(&self) -> String;
    /// Decodes `body` and publishes it (waking the readers).
    fn deliver(&self, body: &[u8]) -> Result<(), LocalError>;
    /// Connects late joiners (they get the history).
    fn refresh(&self) -> Result<(), LocalError>;
}

fn fixed_types<T>() -> String {
    std::any::type_name::<T>().to_string()
}

fn slice_types<T, H>() -> String {
    format!("{}+[{}]", std::any::type_name::<H>(), std::any::type_name::<T>())
}

struct FixedReader<T: Debug + ZeroCopySend + 'static> {
    topic: Topic,
    inlet: Inlet<T, ()>,
}

impl<T: Debug + ZeroCopySend + Wire + 'static> LocalReader for FixedReader<T> {
    fn topic(&self) -> Topic {
        self.topic
    }
    fn types(&self) -> String {
        fixed_types::<T>()
    }
    fn listener(&self) -> &Listener<Ipc> {
        &self.inlet.listener
    }
    fn next_body(&self) -> Result<Option<Vec<u8>>, LocalError> {
        let sample = self.inlet.subscriber.receive().map_err(|e| IpcError::other("receiving a sample", e))?;
        Ok(sample.map(|s| to_bytes(s.payload())))
    }
}

struct SliceReader<T: Debug + ZeroCopySend + Copy + 'static, H: Debug + ZeroCopySend + Default + 'static> {
    topic: Topic,
    inlet: SliceInlet<T, H>,
}

impl<T: Debug + ZeroCopySend + Copy + Wire + 'static, H: Debug + ZeroCopySend + Default + Copy + Wire + 'static> LocalReader
    for SliceReader<T, H>
{
    fn topic(&self) -> Topic {
        self.topic
    }
    fn types(&self) -> String {
        slice_types::<T, H>()
    }
    fn listener(&self) -> &Listener<Ipc> {
        &self.inlet.listener
    }
    fn next_body(&self) -> Result<Option<Vec<u8>>, LocalError> {
        let sample = self.inlet.subscriber.receive().map_err(|e| IpcError::other("receiving a sample", e))?;
        Ok(sample.map(|s| {
            let mut out = to_bytes(s.user_header());
            put_slice(s.payload(), &mut out);
            out
        }))
    }
}

struct FixedWriter<T: Debug + ZeroCopySend + 'static> {
    topic: Topic,
    outlet: Outlet<T, ()>,
}

impl<T: Debug + ZeroCopySend + Wire + 'static> LocalWriter for FixedWriter<T> {
    fn topic(&self) -> Topic {
        self.topic
    }
    fn types(&self) -> String {
        fixed_types::<T>()
    }
    fn deliver(&self, body: &[u8]) -> Result<(), LocalError> {
        Ok(self.outlet.send_value(from_bytes::<T>(body)?)?)
    }
    fn refresh(&self) -> Result<(), LocalError> {
        Ok(self.outlet.refresh()?)
    }
}

struct SliceWriter<T: Debug + ZeroCopySend + Copy + 'static, H: Debug + ZeroCopySend + Default + 'static> {
    topic: Topic,
    outlet: SliceOutlet<T, H>,
    min_item_bytes: usize,
}

impl<T: Debug + ZeroCopySend + Copy + Wire + 'static, H: Debug + ZeroCopySend + Default + Copy + Wire + 'static> LocalWriter
    for SliceWriter<T, H>
{
    fn topic(&self) -> Topic {
        self.topic
    }
    fn types(&self) -> String {
        slice_types::<T, H>()
    }
    fn deliver(&self, body: &[u8]) -> Result<(), LocalError> {
        let mut r = Reader::new(body);
        let header = H::get(&mut r)?;
        let items = get_slice::<T>(&mut r, self.min_item_bytes)?;
        r.finish()?;
        Ok(self.outlet.send_slice(header, &items)?)
    }
    fn refresh(&self) -> Result<(), LocalError> {
        Ok(self.outlet.refresh()?)
    }
}

macro_rules! reader {
    (fixed $t:ty, $node:expr, $s:expr, $topic:expr) => {
        Box::new(FixedReader::<$t> { topic: $topic, inlet: fixed_inlet::<$t>($node, $s, $topic)? })
    };
    (slice $t:ty, $h:ty, $node:expr, $s:expr, $topic:expr) => {
        Box::new(SliceReader::<$t, $h> { topic: $topic, inlet: slice_inlet::<$t, $h>($node, $s, $topic)? })
    };
}

/// Opens the reader of a service the bridge sends.
pub fn open_reader(node: &Node<Ipc>, s: &Services, topic: Topic) -> Result<Box<dyn LocalReader>, IpcError> {
    Ok(match topic {
        Topic::Session => reader!(slice u8, SessionHeader, node, s, topic),
        Topic::Frames => reader!(fixed FrameMsg, node, s, topic),
        Topic::Acks => reader!(fixed EditAckMsg, node, s, topic),
        Topic::Events => Box::new(SliceReader::<u8, EventHeader> { topic, inlet: event_inlet::<EventHeader>(node, s)? }),
        Topic::State => reader!(slice StateItem, StateHeader, node, s, topic),
        Topic::Scene => reader!(slice u8, SceneHeader, node, s, topic),
        Topic::Hulls => reader!(slice HullItem, HullSetHeader, node, s, topic),
        Topic::Spec => reader!(slice u8, AssemblySpecHeader, node, s, topic),
        Topic::Targets => reader!(slice u8, TargetsHeader, node, s, topic),
        Topic::Plan => reader!(slice u8, PlanHeader, node, s, topic),
        Topic::Sim => reader!(slice ObjectPoseWire, SimStateHeader, node, s, topic),
        Topic::SimReport => reader!(slice u8, SimReportHeader, node, s, topic),
        Topic::VizStatus => reader!(fixed VizStatusMsg, node, s, topic),
        Topic::Link => reader!(fixed LinkStatusMsg, node, s, topic),
    })
}

macro_rules! writer {
    (fixed $t:ty, $node:expr, $s:expr, $topic:expr) => {
        Box::new(FixedWriter::<$t> { topic: $topic, outlet: fixed_outlet::<$t>($node, $s, $topic)? })
    };
    (slice $t:ty, $h:ty, $min:expr, $node:expr, $s:expr, $topic:expr) => {
        Box::new(SliceWriter::<$t, $h> { topic: $topic, outlet: slice_outlet::<$t, $h>($node, $s, $topic)?, min_item_bytes: $min })
    };
}

/// The fewest bytes a hull item takes on the link (five u32, one u64, three f64).
const HULL_ITEM_BYTES: usize = 5 * 4 + 8 + 3 * 8;
/// The fewest bytes an object pose takes on the link.
const OBJECT_POSE_BYTES: usize = 2 * 4 + 7 * 8;
/// The fewest bytes a state item takes on the link (four u32, a pose).
const STATE_ITEM_BYTES: usize = 4 * 4 + 7 * 8;

/// Opens the writer of a service the bridge receives.
pub fn open_writer(node: &Node<Ipc>, s: &Services, topic: Topic) -> Result<Box<dyn LocalWriter>, IpcError> {
    Ok(match topic {
        Topic::Session => writer!(slice u8, SessionHeader, 1, node, s, topic),
        Topic::Frames => writer!(fixed FrameMsg, node, s, topic),
        Topic::Acks => writer!(fixed EditAckMsg, node, s, topic),
        Topic::Events => {
            Box::new(SliceWriter::<u8, EventHeader> { topic, outlet: event_outlet::<EventHeader>(node, s)?, min_item_bytes: 1 })
        }
        Topic::State => writer!(slice StateItem, StateHeader, STATE_ITEM_BYTES, node, s, topic),
        Topic::Scene => writer!(slice u8, SceneHeader, 1, node, s, topic),
        Topic::Hulls => writer!(slice HullItem, HullSetHeader, HULL_ITEM_BYTES, node, s, topic),
        Topic::Spec => writer!(slice u8, AssemblySpecHeader, 1, node, s, topic),
        Topic::Targets => writer!(slice u8, TargetsHeader, 1, node, s, topic),
        Topic::Plan => writer!(slice u8, PlanHeader, 1, node, s, topic),
        Topic::Sim => writer!(slice ObjectPoseWire, SimStateHeader, OBJECT_POSE_BYTES, node, s, topic),
        Topic::SimReport => writer!(slice u8, SimReportHeader, 1, node, s, topic),
        Topic::VizStatus => writer!(fixed VizStatusMsg, node, s, topic),
        Topic::Link => writer!(fixed LinkStatusMsg, node, s, topic),
    })
}

/// The message types of `topic` as the link names them (what [`LocalReader::types`] and
/// [`LocalWriter::types`] give for it).
pub fn topic_types(topic: Topic) -> String {
    match topic {
        Topic::Session => slice_types::<u8, SessionHeader>(),
        Topic::Frames => fixed_types::<FrameMsg>(),
        Topic::Acks => fixed_types::<EditAckMsg>(),
        Topic::Events => slice_types::<u8, EventHeader>(),
        Topic::State => slice_types::<StateItem, StateHeader>(),
        Topic::Scene => slice_types::<u8, SceneHeader>(),
        Topic::Hulls => slice_types::<HullItem, HullSetHeader>(),
        Topic::Spec => slice_types::<u8, AssemblySpecHeader>(),
        Topic::Targets => slice_types::<u8, TargetsHeader>(),
        Topic::Plan => slice_types::<u8, PlanHeader>(),
        Topic::Sim => slice_types::<ObjectPoseWire, SimStateHeader>(),
        Topic::SimReport => slice_types::<u8, SimReportHeader>(),
        Topic::VizStatus => fixed_types::<VizStatusMsg>(),
        Topic::Link => fixed_types::<LinkStatusMsg>(),
    }
}
