//! Tandem's bridge between two hosts: the xr host (tandem-xr, optionally tandem-viz) and the
//! robot host (hierarchy, hull, planner, sim). Each host runs one `tandem-bridge`; it reads the
//! configured local iceoryx2 services and sends them over zenoh (mutual TLS), and publishes
//! what the other host's bridge sends on the same local services, with the same message types
//! and layout checks as locally (docs/bridge.md).
//!
//! The library is the pure core (configuration, the byte encoding of the wire types, the
//! envelope with its layout check, the latches, the ROS 2 message); `local` opens the iceoryx2
//! ports; the zenoh session lives in the binary alone.

pub mod codec;
pub mod config;
pub mod envelope;
pub mod latch;
pub mod link;
pub mod local;
pub mod ros2;
pub mod status;
