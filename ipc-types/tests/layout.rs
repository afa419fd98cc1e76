//! A peer whose services carry another layout version is refused with a clear error.

use iceoryx2::prelude::*;
use iceoryx2::service::attribute::{AttributeKey, AttributeSpecifier, AttributeValue};
use tandem_ipc_types::port::{fixed_inlet, slice_inlet};
use tandem_ipc_types::{EditAckMsg, IpcError, Services, StateHeader, StateItem, Topic, LAYOUT_ATTRIBUTE};

#[test]
fn a_service_of_another_layout_version_is_refused() {
    let services = Services::new(&format!("tandem-test-layout-{}", std::process::id())).expect("prefix");
    let node = tandem_ipc_types::node::create_node().expect("node");
    // an "older build" creates the acks service with layout version 1
    let key = AttributeKey::new(LAYOUT_ATTRIBUTE.as_bytes()).expect("key");
    let old = AttributeValue::new(b"1").expect("value");
    let spec = AttributeSpecifier::new().define(&key, &old).expect("define");
    let _other = node
        .service_builder(&services.name(Topic::Acks).expect("name"))
        .publish_subscribe::<EditAckMsg>()
        .history_size(tandem_ipc_types::port::HISTORY)
        .subscriber_max_buffer_size(tandem_ipc_types::port::BUFFER)
        .max_publishers(4)
        .max_subscribers(16)
        .create_with_attributes(&spec)
        .expect("the old build's service");
    let err = fixed_inlet::<EditAckMsg>(&node, &services, Topic::Acks).expect_err("must be refused");
    assert!(matches!(err, IpcError::LayoutMismatch { .. }), "{err:?}");
    assert!(err.to_string().contains("another message layout"), "{err}");
    // the same build connects fine
    slice_inlet::<StateItem, StateHeader>(&node, &services, Topic::State).expect("same layout");
}
