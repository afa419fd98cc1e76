//! Service names under a prefix, and the layout version check when a peer connects.

use std::fmt::Debug;

use iceoryx2::prelude::{SemanticString, ServiceName};
use iceoryx2::service::attribute::{AttributeSpecifier, AttributeVerifier};

use crate::wire::LAYOUT_VERSION;

/// The attribute every Tandem service carries: the layout version of its messages.
pub const LAYOUT_ATTRIBUTE: &str = "tandem.layout_version";
/// The default service prefix.
pub const DEFAULT_PREFIX: &str = "tandem";

/// What went wrong connecting to the other processes.
#[derive(Debug, thiserror::Error)]
pub enum IpcError {
    /// The iceoryx2 configuration named by [`crate::node::CONFIG_ENV`] is unusable.
    #[error("{0}")]
    Config(String),
    /// The prefix or a name built from it is not a valid service name.
    #[error("{0:?} is not a valid iceoryx2 service name")]
    BadName(String),
    /// A peer created the service with another layout version.
    #[error("service {service} was created by a Tandem process with another message layout (this one speaks layout version {ours}); stop the other processes of this prefix and start all of them from the same build")]
    LayoutMismatch {
        /// The service.
        service: String,
        /// Our layout version.
        ours: u64,
    },
    /// A received header carries another layout version than this build's.
    #[error("the {peer} process speaks message layout version {theirs}, this one {ours}; start all processes from the same build")]
    PeerLayout {
        /// The sending process.
        peer: String,
        /// The header's layout version.
        theirs: u64,
        /// Ours.
        ours: u64,
    },
    /// A peer uses other types on the service (another build, or a foreign program).
    #[error("service {service} carries other message types than this build's ({reason}); start all processes from the same build or choose another --prefix")]
    IncompatibleTypes {
        /// The service.
        service: String,
        /// iceoryx2's reason.
        reason: String,
    },
    /// Any other iceoryx2 failure.
    #[error("{what}: {reason}")]
    Iceoryx {
        /// What was being done.
        what: String,
        /// iceoryx2's reason.
        reason: String,
    },
}

impl IpcError {
    /// Classifies an iceoryx2 failure to open or create `service`.
    pub fn open(service: &str, e: impl Debug) -> IpcError {
        let reason = format!("{e:?}");
        if reason.contains("IncompatibleAttributes") {
            IpcError::LayoutMismatch { service: service.to_string(), ours: LAYOUT_VERSION }
        } else if reason.contains("IncompatibleTypes") || reason.contains("IncompatibleMessagingPattern") {
            IpcError::IncompatibleTypes { service: service.to_string(), reason }
        } else {
            IpcError::Iceoryx { what: format!("opening service {service}"), reason }
        }
    }

    /// Wraps any other iceoryx2 failure.
    pub fn other(what: impl Into<String>, e: impl Debug) -> IpcError {
        IpcError::Iceoryx { what: what.into(), reason: format!("{e:?}") }
    }
}

/// The services of a session.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Topic {
    /// xr → hierarchy: [`crate::SessionHeader`] + JSON [`crate::SessionSpec`].
    Session,
    /// xr → hierarchy: [`crate::FrameMsg`].
    Frames,
    /// hierarchy → xr: [`crate::EditAckMsg`].
    Acks,
    /// hierarchy → all: [`crate::EventHeader`] + JSON `tandem_journal::EditEvent`: every
    /// accepted edit, in seq order, with a deep queue and history (see
    /// [`crate::port::EVENT_QUEUE`]), so that an observer that falls behind a fast source, or
    /// joins late, still gets each event.
    Events,
    /// hierarchy → all: [`crate::StateHeader`] + JSON.
    State,
    /// hierarchy → all: [`crate::SceneHeader`] + JSON.
    Scene,
    /// hull → all: [`crate::HullSetHeader`] + [`crate::HullItem`]s.
    Hulls,
    /// hierarchy → planner: [`crate::AssemblySpecHeader`] + JSON.
    Spec,
    /// sim → planner: [`crate::TargetsHeader`] + JSON [`crate::spec::TargetsPayload`] (the
    /// settled poses the planner plans to).
    Targets,
    /// planner → sim, viz: [`crate::PlanHeader`] + JSON.
    Plan,
    /// sim → viz: [`crate::SimStateHeader`] + [`crate::ObjectPoseWire`]s, with a deep queue
    /// ([`crate::port::SIM_STATE_QUEUE`]) so that a subscriber logging every state keeps them.
    Sim,
    /// sim → all: [`crate::SimReportHeader`] + JSON.
    SimReport,
    /// viz → supervisor: [`crate::VizStatusMsg`] (what the recording holds so far).
    VizStatus,
    /// bridge → this host: [`crate::LinkStatusMsg`] (the link to the other host; never crosses).
    Link,
}

impl Topic {
    /// The last part of the service name.
    pub fn suffix(self) -> &'static str {
        match self {
            Topic::Session => "xr/session",
            Topic::Frames => "xr/frames",
            Topic::Acks => "hierarchy/acks",
            Topic::Events => "hierarchy/events",
            Topic::State => "hierarchy/state",
            Topic::Scene => "hierarchy/scene",
            Topic::Hulls => "hull/sets",
            Topic::Spec => "hierarchy/spec",
            Topic::Targets => "sim/targets",
            Topic::Plan => "planner/plan",
            Topic::Sim => "sim/state",
            Topic::SimReport => "sim/report",
            Topic::VizStatus => "viz/status",
            Topic::Link => "bridge/link",
        }
    }
}

/// The service names of one session: `PREFIX/xr/frames`, `PREFIX/hierarchy/state`, … Two
/// sessions with different prefixes run side by side without seeing each other. Each topic
/// has a publish-subscribe service and an event service of the same name (the wake-up).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Services {
    prefix: String,
}

impl Default for Services {
    fn default() -> Self {
        Self { prefix: DEFAULT_PREFIX.to_string() }
    }
}

impl Services {
    /// Services under `prefix` (no trailing slash).
    pub fn new(prefix: &str) -> Result<Services, IpcError> {
        let prefix = prefix.trim_end_matches('/');
        if prefix.is_empty() {
            return Err(IpcError::BadName(prefix.to_string()));
        }
        let s = Services { prefix: prefix.to_string() };
        s.name(Topic::Frames)?;
        Ok(s)
    }

    /// The prefix.
    pub fn prefix(&self) -> &str {
        &self.prefix
    }

    /// The full name of a topic as text.
    pub fn text(&self, topic: Topic) -> String {
        format!("{}/{}", self.prefix, topic.suffix())
    }

    /// The service name of a topic.
    pub fn name(&self, topic: Topic) -> Result<ServiceName, IpcError> {
        let text = self.text(topic);
        ServiceName::new(&text).map_err(|_| IpcError::BadName(text))
    }
}

/// The attributes a service is created with: the layout version.
pub fn layout_attributes() -> Result<AttributeSpecifier, IpcError> {
    let (k, v) = key_value()?;
    AttributeSpecifier::new().define(&k, &v).map_err(|e| IpcError::other("defining the layout attribute", e))
}

/// The attributes a peer requires when it opens or creates a service: the same layout version.
pub fn layout_verifier() -> Result<AttributeVerifier, IpcError> {
    let (k, v) = key_value()?;
    AttributeVerifier::new().require(&k, &v).map_err(|e| IpcError::other("requiring the layout attribute", e))
}

fn key_value() -> Result<(iceoryx2::service::attribute::AttributeKey, iceoryx2::service::attribute::AttributeValue), IpcError>
{
    let k = iceoryx2::service::attribute::AttributeKey::new(LAYOUT_ATTRIBUTE.as_bytes())
        .map_err(|e| IpcError::other("naming the layout attribute", e))?;
    let v = iceoryx2::service::attribute::AttributeValue::new(LAYOUT_VERSION.to_string().as_bytes())
        .map_err(|e| IpcError::other("writing the layout attribute", e))?;
    Ok((k, v))
}
