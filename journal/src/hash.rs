//! The state hash: BLAKE3 over a canonical binary encoding of the state (objects in scene
//! order, groups in id order, floats by their bits, little-endian), so the same state gives
//! the same hash on every run and platform. The event count `seq` is not part of it, so undo
//! followed by redo returns to the same hash.

use crate::hierarchy::{Group, ObjectState, Patch, State};
use crate::pose::Pose;

struct Canon(blake3::Hasher);

impl Canon {
    fn u8(&mut self, v: u8) {
        self.0.update(&[v]);
    }
    fn u32(&mut self, v: u32) {
        self.0.update(&v.to_le_bytes());
    }
    fn u64(&mut self, v: u64) {
        self.0.update(&v.to_le_bytes());
    }
    fn f64(&mut self, v: f64) {
        self.0.update(&v.to_bits().to_le_bytes());
    }
    fn str(&mut self, s: &str) {
        self.u64(s.len() as u64);
        self.0.update(s.as_bytes());
    }
    fn opt_u32(&mut self, v: Option<u32>) {
        match v {
            None => self.u8(0),
            Some(x) => {
                self.u8(1);
                self.u32(x);
            }
        }
    }
    fn pose(&mut self, p: &Pose) {
        for v in p.translation.to_array() {
            self.f64(v);
        }
        for v in p.rotation.to_array() {
            self.f64(v);
        }
    }
    fn object(&mut self, o: &ObjectState) {
        self.str(&o.name);
        self.opt_u32(o.group.map(|g| g.0));
        self.pose(&o.pose);
    }
    fn group(&mut self, g: &Group) {
        self.u32(g.id.0);
        self.u8(g.mode as u8);
        self.opt_u32(g.parent.map(|p| p.0));
        self.u64(g.objects.len() as u64);
        for &o in &g.objects {
            self.u32(o);
        }
        self.u64(g.children.len() as u64);
        for c in &g.children {
            self.u32(c.0);
        }
        self.pose(&g.pose);
    }
    fn patch(&mut self, p: &Patch) {
        self.u64(p.objects.len() as u64);
        for (i, o) in &p.objects {
            self.u32(*i);
            self.object(o);
        }
        self.u64(p.groups.len() as u64);
        for (id, g) in &p.groups {
            self.u32(id.0);
            match g {
                None => self.u8(0),
                Some(g) => {
                    self.u8(1);
                    self.group(g);
                }
            }
        }
        self.u32(p.next_group);
        self.u8(u8::from(p.exported));
    }
}

impl Patch {
    /// The hash of the patch's content (the state hash covers the undo and redo stacks through
    /// these), computed once and kept.
    pub(crate) fn digest(&self) -> &[u8; 32] {
        self.digest.get_or_init(|| {
            let mut c = Canon(blake3::Hasher::new());
            c.str("tandem-patch-v1");
            c.patch(self);
            *c.0.finalize().as_bytes()
        })
    }
}

impl State {
    /// The state hash (32 bytes).
    pub fn hash(&self) -> [u8; 32] {
        let mut c = Canon(blake3::Hasher::new());
        c.str("tandem-state-v1");
        c.u64(self.objects.len() as u64);
        for o in &self.objects {
            c.object(o);
        }
        c.u64(self.groups.len() as u64);
        for g in self.groups.values() {
            c.group(g);
        }
        c.u32(self.next_group);
        c.u8(u8::from(self.exported));
        c.u64(self.undo.len() as u64);
        for p in &self.undo {
            c.0.update(p.digest());
        }
        c.u64(self.redo.len() as u64);
        for p in &self.redo {
            c.0.update(p.digest());
        }
        *c.0.finalize().as_bytes()
    }

    /// The state hash as 64 hex digits.
    pub fn hash_hex(&self) -> String {
        blake3::Hash::from_bytes(self.hash()).to_hex().to_string()
    }
}
