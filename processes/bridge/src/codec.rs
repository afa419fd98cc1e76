//! The bridge's byte encoding of Tandem's `#[repr(C)]` wire types (the pure core of the link).
//!
//! Locally the processes share the structs themselves in shared memory; across the network the
//! bridge writes every field explicitly, little-endian, in declaration order (fixed texts as
//! their length and the used bytes only), so that no padding byte and no host layout leaves the
//! machine. Each struct's encoder is generated from a list of its fields, and its decoder builds
//! the struct with a literal of those fields: a field left out of the list does not compile.

use tandem_ipc_types::{
    AssemblySpecHeader, CommandResultWire, ControllerFrameWire, EditAckMsg, EditCommandWire, EventHeader, FrameMsg, HandWire,
    HashText, HullItem, HullSetHeader, NameText, ObjectPoseWire, PlanHeader, PoseWire, ReasonText, SceneHeader,
    SessionHeader, SimReportHeader, SimStateHeader, StateHeader, StateItem, TargetsHeader, VizStatusMsg, LinkStatusMsg,
};

/// Why bytes from the peer could not be decoded.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum CodecError {
    /// The message ended before the field.
    #[error("the message ends early: {needed} more bytes needed at offset {offset}")]
    Truncated {
        /// Where the field starts.
        offset: usize,
        /// Bytes missing.
        needed: usize,
    },
    /// A fixed text is longer than its capacity.
    #[error("a text of {len} bytes exceeds its capacity of {capacity}")]
    TextTooLong {
        /// The length on the wire.
        len: usize,
        /// The type's capacity.
        capacity: usize,
    },
    /// Bytes left over after the message.
    #[error("{0} bytes are left over after the message")]
    Trailing(usize),
    /// A slice count that cannot be right (larger than the bytes that follow).
    #[error("a slice of {count} items cannot fit in the {left} bytes left")]
    BadCount {
        /// The count on the wire.
        count: u64,
        /// The bytes left.
        left: usize,
    },
}

/// Reads fields off a byte slice.
#[derive(Debug)]
pub struct Reader<'a> {
    bytes: &'a [u8],
    offset: usize,
}

impl<'a> Reader<'a> {
    /// A reader at the start of `bytes`.
    pub fn new(bytes: &'a [u8]) -> Reader<'a> {
        Reader { bytes, offset: 0 }
    }

    /// The next `n` bytes.
    pub fn take(&mut self, n: usize) -> Result<&'a [u8], CodecError> {
        let left = self.bytes.len() - self.offset;
        if n > left {
            return Err(CodecError::Truncated { offset: self.offset, needed: n - left });
        }
        let out = &self.bytes[self.offset..self.offset + n];
        self.offset += n;
        Ok(out)
    }

    /// The next `N` bytes as an array.
    fn array<const N: usize>(&mut self) -> Result<[u8; N], CodecError> {
        let mut out = [0u8; N];
        out.copy_from_slice(self.take(N)?);
        Ok(out)
    }

    /// Bytes not read yet.
    pub fn rest(&mut self) -> &'a [u8] {
        let out = &self.bytes[self.offset..];
        self.offset = self.bytes.len();
        out
    }

    /// Bytes left.
    pub fn left(&self) -> usize {
        self.bytes.len() - self.offset
    }

    /// Fails unless every byte was read.
    pub fn finish(&self) -> Result<(), CodecError> {
        match self.left() {
            0 => Ok(()),
            n => Err(CodecError::Trailing(n)),
        }
    }
}

/// A value with an explicit byte encoding.
pub trait Wire: Sized {
    /// Appends the encoding.
    fn put(&self, out: &mut Vec<u8>);
    /// Reads one value.
    fn get(r: &mut Reader<'_>) -> Result<Self, CodecError>;
}

macro_rules! wire_number {
    ($($t:ty),*) => {$(
        impl Wire for $t {
            fn put(&self, out: &mut Vec<u8>) {
                out.extend_from_slice(&self.to_le_bytes());
            }
            fn get(r: &mut Reader<'_>) -> Result<Self, CodecError> {
                Ok(<$t>::from_le_bytes(r.array()?))
            }
        }
    )*};
}
wire_number!(u8, u32, u64, f64);

impl<T: Wire + Copy + Default, const N: usize> Wire for [T; N] {
    fn put(&self, out: &mut Vec<u8>) {
        for x in self {
            x.put(out);
        }
    }
    fn get(r: &mut Reader<'_>) -> Result<Self, CodecError> {
        let mut out = [T::default(); N];
        for x in out.iter_mut() {
            *x = T::get(r)?;
        }
        Ok(out)
    }
}

macro_rules! wire_text {
    ($($t:ty),*) => {$(
        impl Wire for $t {
            fn put(&self, out: &mut Vec<u8>) {
                let used = self.as_bytes();
                (used.len() as u32).put(out);
                out.extend_from_slice(used);
            }
            fn get(r: &mut Reader<'_>) -> Result<Self, CodecError> {
                let len = u32::get(r)? as usize;
                if len > <$t>::CAPACITY {
                    return Err(CodecError::TextTooLong { len, capacity: <$t>::CAPACITY });
                }
                let mut out = <$t>::default();
                out.bytes[..len].copy_from_slice(r.take(len)?);
                out.len = len as u32;
                Ok(out)
            }
        }
    )*};
}
wire_text!(NameText, ReasonText, HashText);

macro_rules! wire_struct {
    ($($t:ident { $($f:ident),* $(,)? })*) => {$(
        impl Wire for $t {
            fn put(&self, out: &mut Vec<u8>) {
                $(self.$f.put(out);)*
            }
            fn get(r: &mut Reader<'_>) -> Result<Self, CodecError> {
                Ok($t { $($f: Wire::get(r)?),* })
            }
        }
    )*};
}

wire_struct! {
    PoseWire { translation_m, rotation_xyzw }
    HandWire { aim, grip, trigger, squeeze, thumbstick, buttons, tracking }
    ControllerFrameWire { time_ns, head, left, right }
    EditCommandWire { kind, group_a, group_b, object_count, objects, pose }
    FrameMsg { layout_version, kind, command_count, frame_index, state_seq, sender_cpu, reserved, frame, commands }
    CommandResultWire { accepted, reserved, seq, reason }
    EditAckMsg { layout_version, epoch, frame_index, state_seq, state_hash, result_count, finished, sender_cpu, reserved, results }
    StateHeader { layout_version, epoch, seq, frames_journaled, finished, exported, state_hash }
    EventHeader { layout_version, epoch, seq, frame_index }
    VizStatusMsg {
        layout_version, states_logged, events_logged, events_missed, rejections_logged, frames_received, frames_logged,
        plans_logged, sim_states_logged, sim_states_missed, closed, flush_failed
    }
    LinkStatusMsg { layout_version, up, peer, downs, for_ms }
    SceneHeader { layout_version, epoch }
    HullItem { kind, group, a, b, c, reserved, version, position_m }
    HullSetHeader { layout_version, state_seq, group_count, recomputed_count, state_hash }
    AssemblySpecHeader { layout_version, seq, state_hash }
    TargetsHeader { layout_version, spec_seq, ok, reserved }
    PlanHeader { layout_version, spec_seq, ok, reserved }
    ObjectPoseWire { object, reserved, pose }
    StateItem { kind, a, b, c, pose }
    SimStateHeader {
        layout_version, spec_seq, sim_time_ns, joint_positions_rad, joint_velocities_rad_per_s, segment, done, state_index
    }
    SimReportHeader { layout_version, spec_seq, ok, success }
    SessionHeader { layout_version }
}

/// Appends a slice: its length, then each item.
pub fn put_slice<T: Wire>(items: &[T], out: &mut Vec<u8>) {
    (items.len() as u64).put(out);
    for x in items {
        x.put(out);
    }
}

/// Reads a slice written by [`put_slice`]; `min_item_bytes` bounds the count by the bytes left.
pub fn get_slice<T: Wire>(r: &mut Reader<'_>, min_item_bytes: usize) -> Result<Vec<T>, CodecError> {
    let count = u64::get(r)?;
    let left = r.left();
    if count.saturating_mul(min_item_bytes.max(1) as u64) > left as u64 {
        return Err(CodecError::BadCount { count, left });
    }
    (0..count).map(|_| T::get(r)).collect()
}

/// Encodes one value.
pub fn to_bytes<T: Wire>(value: &T) -> Vec<u8> {
    let mut out = Vec::new();
    value.put(&mut out);
    out
}

/// Decodes one value that must use every byte.
pub fn from_bytes<T: Wire>(bytes: &[u8]) -> Result<T, CodecError> {
    let mut r = Reader::new(bytes);
    let v = T::get(&mut r)?;
    r.finish()?;
    Ok(v)
}

#[cfg(test)]
mod tests {
    use super::*;
    use tandem_ipc_types::LAYOUT_VERSION;

    fn pose(k: f64) -> PoseWire {
        PoseWire { translation_m: [k, -k, 0.5 * k], rotation_xyzw: [0.0, 0.0, (k * 0.1).sin(), (k * 0.1).cos()] }
    }

    fn frame() -> FrameMsg {
        let hand = |k| HandWire {
            aim: pose(k),
            grip: pose(k + 1.0),
            trigger: 0.25,
            squeeze: 1.0,
            thumbstick: [-0.5, 0.125],
            buttons: 5,
            tracking: 3,
        };
        let mut commands = [EditCommandWire::default(); 4];
        commands[1] = EditCommandWire {
            kind: 3,
            group_a: 7,
            group_b: 9,
            object_count: 2,
            objects: [NameText::lossy("gear-ä"), NameText::lossy("shaft")],
            pose: pose(3.0),
        };
        FrameMsg {
            layout_version: LAYOUT_VERSION,
            kind: 1,
            command_count: 2,
            frame_index: 42,
            state_seq: 17,
            sender_cpu: 2,
            reserved: 0,
            frame: ControllerFrameWire { time_ns: 123_456_789, head: pose(9.0), left: hand(1.0), right: hand(2.0) },
            commands,
        }
    }

    #[test]
    fn every_field_of_a_frame_and_an_ack_comes_back() {
        let f = frame();
        assert_eq!(from_bytes::<FrameMsg>(&to_bytes(&f)), Ok(f));
        let mut results = [CommandResultWire::default(); 4];
        results[0] = CommandResultWire { accepted: 1, reserved: 0, seq: 5, reason: ReasonText::default() };
        results[1] = CommandResultWire { accepted: 0, reserved: 0, seq: 0, reason: ReasonText::lossy("not in a group") };
        let ack = EditAckMsg {
            layout_version: LAYOUT_VERSION,
            epoch: 991,
            frame_index: 42,
            state_seq: 5,
            state_hash: HashText::lossy(&"ab".repeat(32)),
            result_count: 2,
            finished: 0,
            sender_cpu: 1,
            reserved: 0,
            results,
        };
        assert_eq!(from_bytes::<EditAckMsg>(&to_bytes(&ack)), Ok(ack));
    }

    #[test]
    fn a_frame_costs_its_used_text_not_its_capacity() {
        // eight names of 64 bytes' capacity, 12 bytes used: 740 bytes (1240 at capacity)
        assert!(to_bytes(&frame()).len() < 1000, "{}", to_bytes(&frame()).len());
    }

    #[test]
    fn cut_long_or_padded_input_is_an_error_not_a_value() {
        let bytes = to_bytes(&frame());
        for cut in [0, 1, 7, bytes.len() / 2, bytes.len() - 1] {
            assert!(matches!(from_bytes::<FrameMsg>(&bytes[..cut]), Err(CodecError::Truncated { .. })), "cut at {cut}");
        }
        let mut longer = bytes.clone();
        longer.push(0);
        assert_eq!(from_bytes::<FrameMsg>(&longer), Err(CodecError::Trailing(1)));
        // a name claiming more than its 64-byte capacity
        let mut out = Vec::new();
        200u32.put(&mut out);
        out.extend_from_slice(&[b'x'; 200]);
        assert_eq!(from_bytes::<NameText>(&out), Err(CodecError::TextTooLong { len: 200, capacity: 64 }));
    }

    #[test]
    fn slices_round_trip_and_an_impossible_count_is_refused() {
        let items: Vec<HullItem> = (0..5)
            .map(|i| HullItem { kind: 2, group: 1, a: i, b: 0, c: 0, reserved: 0, version: 3, position_m: [i as f64, 0.5, -1.0] })
            .collect();
        let mut out = Vec::new();
        put_slice(&items, &mut out);
        let mut r = Reader::new(&out);
        assert_eq!(get_slice::<HullItem>(&mut r, 8).as_deref(), Ok(items.as_slice()));
        assert_eq!(r.finish(), Ok(()));
        let mut bad = Vec::new();
        u64::MAX.put(&mut bad);
        assert!(matches!(get_slice::<HullItem>(&mut Reader::new(&bad), 8), Err(CodecError::BadCount { .. })));
    }
}
