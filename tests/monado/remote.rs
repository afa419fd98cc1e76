//! A client of Monado's remote driver (`src/xrt/drivers/remote/`, Monado 25.0): it accepts one
//! TCP connection on port 4242, writes two `struct r_remote_data` (its reset and latest state),
//! then reads one `struct r_remote_data` per update and makes it the devices' latest state: the
//! head (`r_head_data::center`, the OpenXR view space) and two controllers that Monado presents
//! as `valve/index_controller` (aim and grip poses are the one pose sent). The layout below is
//! `r_interface.h`'s (`R_HEADER_VALUE` "mndrmt3"), little-endian, with `struct xrt_pose` as
//! orientation `(x, y, z, w)` then position; poses are in Monado's tracking space, which its
//! remote builder makes the STAGE space.
//!
//! Each update carries a marker the grammar never reads: the head's stage x is
//! `k · MARKER_STEP_M` for update `k`, so the frames tandem-xr records say which update they saw.

use std::io::{Read, Write};
use std::net::TcpStream;
use std::time::Duration;

use tandem_openxr_test_runtime::session_file::{FrameSample, HandSample, PoseF32};

use crate::rig::Rig;

/// `R_HEADER_VALUE`: `*(uint64_t *)"mndrmt3\0"`.
const HEADER: [u8; 8] = *b"mndrmt3\0";
/// `sizeof(struct xrt_pose)`: quaternion (16) + vector (12).
const POSE: usize = 28;
/// `sizeof(struct r_head_data)`: two views of fov (16) + pose (28) + pad (4), the centre pose,
/// `per_view_data_valid` and three pad bytes.
const HEAD: usize = 2 * 48 + POSE + 4;
/// `sizeof(struct r_remote_controller_data)`: pose, linear and angular velocity, five curls,
/// the analog values (trigger, squeeze, squeeze force, thumbstick x y, trackpad force,
/// trackpad x y: 8 floats) and 16 booleans.
const CONTROLLER: usize = POSE + 12 + 12 + 20 + 8 * 4 + 16;
/// `sizeof(struct r_remote_data)`.
pub const PACKET: usize = 8 + HEAD + 2 * CONTROLLER;
/// The head's stage x per update (the marker).
pub const MARKER_STEP_M: f64 = 1e-3;

fn put_f32s(out: &mut Vec<u8>, v: &[f32]) {
    for x in v {
        out.extend_from_slice(&x.to_le_bytes());
    }
}

fn put_pose(out: &mut Vec<u8>, p: &PoseF32) {
    put_f32s(out, &p.orientation);
    put_f32s(out, &p.position);
}

fn put_controller(out: &mut Vec<u8>, h: &HandSample, left: bool) {
    let start = out.len();
    // the scripts hold aim and grip together; the driver has one pose
    put_pose(out, &h.aim);
    put_f32s(out, &[0.0; 3 + 3 + 5]); // velocities, hand curls
    // trigger, squeeze, squeeze force, thumbstick x y, trackpad force, trackpad x y
    put_f32s(out, &[h.trigger, h.squeeze, 0.0, h.thumbstick[0], h.thumbstick[1], 0.0, 0.0, 0.0]);
    let tracked = h.aim_valid || h.grip_valid;
    // hand_tracking_active, active, system click/touch (the Index controller's menu: the left
    // one), A click/touch, B click/touch, trigger click/touch, thumbstick click/touch, trackpad
    // touch, three pad bytes
    let bools = [
        false,
        tracked,
        left && h.menu,
        false,
        h.primary,
        false,
        h.secondary,
        false,
        false,
        false,
        h.thumbstick_click,
        false,
        false,
        false,
        false,
        false,
    ];
    out.extend(bools.iter().map(|b| u8::from(*b)));
    assert_eq!(out.len() - start, CONTROLLER);
}

/// One update: the sample's controllers and a head that carries marker `k`.
pub fn packet(sample: &FrameSample, k: usize) -> Vec<u8> {
    let mut out = Vec::with_capacity(PACKET);
    out.extend_from_slice(&HEADER);
    // views: no per-view data (the driver then uses its defaults)
    out.extend_from_slice(&[0u8; 2 * 48]);
    let mut head = sample.head;
    head.position[0] = (k as f64 * MARKER_STEP_M) as f32;
    put_pose(&mut out, &head);
    out.extend_from_slice(&[0u8; 4]);
    put_controller(&mut out, &sample.hands[0], true);
    put_controller(&mut out, &sample.hands[1], false);
    assert_eq!(out.len(), PACKET);
    out
}

/// The marker of a head whose stage x is `x_m`.
pub fn marker_of(x_m: f64) -> Option<usize> {
    let k = (x_m / MARKER_STEP_M).round();
    (k >= 0.0 && (x_m - k * MARKER_STEP_M).abs() < MARKER_STEP_M / 4.0).then_some(k as usize)
}

/// A connection to the remote driver.
#[derive(Debug)]
pub struct Driver {
    stream: TcpStream,
}

impl Driver {
    /// Connects to 127.0.0.1:4242 once Monado says it listens, and reads its two packets.
    pub fn connect(rig: &mut Rig) -> Driver {
        rig.procs.wait_monado_line("Listening on port '4242'");
        let stream = TcpStream::connect(("127.0.0.1", 4242)).expect("connecting to Monado's remote driver on 127.0.0.1:4242");
        stream.set_nodelay(true).expect("nodelay");
        stream.set_read_timeout(Some(Duration::from_secs(60))).expect("timeout");
        let mut first = [0u8; 2 * PACKET];
        (&stream).read_exact(&mut first).expect("the driver's reset and latest packets");
        // the hub's reset state (r_hub.c: no header; head at y 1.6 m, controllers at x ∓0.2 m,
        // y 1.3 m, z -0.5 m) read with this layout: a check of the layout against Monado itself
        let f = |at: usize| f32::from_le_bytes(first[at..at + 4].try_into().expect("4 bytes"));
        let head = 8 + 2 * 48;
        let left = 8 + HEAD;
        let right = left + CONTROLLER;
        let got = [f(head + 12), f(head + 20), f(left + 12), f(left + 16), f(left + 20), f(right + 16), f(right + 24)];
        assert_eq!(got, [1.0, 1.6, 1.0, -0.2, 1.3, 0.2, -0.5], "not Monado 25's remote protocol: the reset packet reads {got:?}");
        Driver { stream }
    }

    /// Sends update `k`.
    pub fn send(&mut self, sample: &FrameSample, k: usize) {
        self.stream.write_all(&packet(sample, k)).expect("sending an update to the remote driver");
    }
}

#[test]
fn the_packet_is_the_c_structs_size() {
    // 8 + 128 + 2 * 120, as r_interface.h's comments add up
    assert_eq!((HEAD, CONTROLLER, PACKET), (128, 120, 376));
    assert_eq!(marker_of(0.0), Some(0));
    assert_eq!(marker_of(f64::from((1269.0 * MARKER_STEP_M) as f32)), Some(1269));
    assert_eq!(marker_of(0.0004), None);
}
