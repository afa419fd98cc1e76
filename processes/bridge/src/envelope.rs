//! The envelope of every message on the link (pure): a magic, the sender's layout version and
//! the message types of the topic, then the body. A receiver built from another layout, or
//! configured with other types on the topic, refuses the message with the same words as a
//! local peer (tandem_ipc_types' layout check).

use crate::codec::{CodecError, Reader, Wire};

/// The first bytes of every message on the link.
pub const MAGIC: [u8; 4] = *b"TDB1";

/// Why a message from the peer was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum EnvelopeError {
    /// Not a Tandem bridge message.
    #[error("not a Tandem bridge message (no TDB1 magic)")]
    Magic,
    /// Another layout version.
    #[error("the peer bridge speaks message layout version {theirs}, this one {ours}; run both hosts from the same build")]
    Layout {
        /// The peer's.
        theirs: u64,
        /// Ours.
        ours: u64,
    },
    /// Other message types on the topic.
    #[error("the peer sends {theirs} on {topic}, this build expects {ours}; run both hosts from the same build")]
    Types {
        /// The topic.
        topic: String,
        /// The peer's types.
        theirs: String,
        /// Ours.
        ours: String,
    },
    /// The body does not decode.
    #[error("a message on {topic} does not decode: {source}")]
    Body {
        /// The topic.
        topic: String,
        /// Why.
        source: CodecError,
    },
}

/// Wraps `body` for `topic` with our layout version and the topic's types.
pub fn seal(layout_version: u64, types: &str, body: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(body.len() + types.len() + 16);
    out.extend_from_slice(&MAGIC);
    layout_version.put(&mut out);
    (types.len() as u32).put(&mut out);
    out.extend_from_slice(types.as_bytes());
    out.extend_from_slice(body);
    out
}

/// Checks the envelope against our layout version and the topic's types; returns the body.
pub fn open<'a>(bytes: &'a [u8], layout_version: u64, types: &str, topic: &str) -> Result<&'a [u8], EnvelopeError> {
    let mut r = Reader::new(bytes);
    if r.take(4).ok() != Some(&MAGIC[..]) {
        return Err(EnvelopeError::Magic);
    }
    let body_err = |source| EnvelopeError::Body { topic: topic.to_string(), source };
    let theirs = u64::get(&mut r).map_err(body_err)?;
    if theirs != layout_version {
        return Err(EnvelopeError::Layout { theirs, ours: layout_version });
    }
    let len = u32::get(&mut r).map_err(body_err)? as usize;
    let their_types = r.take(len).map_err(body_err)?;
    if their_types != types.as_bytes() {
        return Err(EnvelopeError::Types {
            topic: topic.to_string(),
            theirs: String::from_utf8_lossy(their_types).into_owned(),
            ours: types.to_string(),
        });
    }
    Ok(r.rest())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_sealed_body_opens_only_with_the_same_layout_and_types() {
        let sealed = seal(6, "FrameMsg", b"body");
        assert_eq!(open(&sealed, 6, "FrameMsg", "xr/frames"), Ok(&b"body"[..]));
        assert_eq!(open(&sealed, 7, "FrameMsg", "xr/frames"), Err(EnvelopeError::Layout { theirs: 6, ours: 7 }));
        assert!(matches!(open(&sealed, 6, "EditAckMsg", "xr/frames"), Err(EnvelopeError::Types { .. })));
        assert_eq!(open(b"TDB0whatever", 6, "FrameMsg", "xr/frames"), Err(EnvelopeError::Magic));
        assert!(matches!(open(&sealed[..10], 6, "FrameMsg", "xr/frames"), Err(EnvelopeError::Body { .. })));
        let msg = open(&sealed, 7, "FrameMsg", "xr/frames").err().map(|e| e.to_string()).unwrap_or_default();
        assert!(msg.contains("layout version 6") && msg.contains("same build"), "{msg}");
    }
}
