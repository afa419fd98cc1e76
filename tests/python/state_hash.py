"""An independent implementation of Tandem's state hash, written from docs/journal.md
("The state hash: byte-level specification") alone, with Python's `blake3` package.

Usage:
  state_hash.py hash < STATE.json
      prints the encoding (hex), its length, the patch digests and the hash of one state (the
      worked example of docs/journal.md is checked this way)
  state_hash.py check JOURNAL.mcap STATES.jsonl
      JOURNAL: a Tandem journal, read here with Python's `mcap` package (not with our reader);
      STATES: one JSON line per seq 0..N, {"seq": S, "state": STATE} (the state as the
      journal's snapshots store it). Checks, for every seq >= 1, that the hash of the state
      equals the state_hash the journal's edit event S records, and for every snapshot in the
      journal that the hash of its state equals its recorded state_hash. Prints a JSON summary;
      exits 1 at the first mismatch, naming it.
"""

import json
import struct
import sys

import blake3
from mcap.reader import make_reader

MODES = {"relative": 0, "absolute": 1}


class Enc:
    """The canonical encoding: little-endian integers, floats by their IEEE-754 bits."""

    def __init__(self):
        self.b = bytearray()

    def u8(self, v):
        self.b += struct.pack("<B", v)

    def u32(self, v):
        self.b += struct.pack("<I", v)

    def u64(self, v):
        self.b += struct.pack("<Q", v)

    def f64(self, v):
        self.b += struct.pack("<d", float(v))

    def str(self, s):
        data = s.encode("utf-8")
        self.u64(len(data))
        self.b += data

    def opt_u32(self, v):
        if v is None:
            self.u8(0)
        else:
            self.u8(1)
            self.u32(v)

    def pose(self, p):
        t, q = p["translation"], p["rotation"]
        assert len(t) == 3 and len(q) == 4
        for v in t + q:  # x, y, z, then quaternion x, y, z, w
            self.f64(v)

    def object(self, o):
        self.str(o["name"])
        self.opt_u32(o["group"])
        self.pose(o["pose"])

    def group(self, g):
        self.u32(g["id"])
        self.u8(MODES[g["mode"]])
        self.opt_u32(g["parent"])
        self.u64(len(g["objects"]))
        for i in g["objects"]:
            self.u32(i)
        self.u64(len(g["children"]))
        for c in g["children"]:
            self.u32(c)
        self.pose(g["pose"])


def patch_digest(p):
    e = Enc()
    e.str("tandem-patch-v1")
    e.u64(len(p["objects"]))
    for index, o in p["objects"]:
        e.u32(index)
        e.object(o)
    e.u64(len(p["groups"]))
    for gid, g in p["groups"]:
        e.u32(gid)
        if g is None:
            e.u8(0)
        else:
            e.u8(1)
            e.group(g)
    e.u32(p["next_group"])
    e.u8(1 if p["exported"] else 0)
    return blake3.blake3(bytes(e.b)).digest()


def encode_state(s):
    e = Enc()
    e.str("tandem-state-v1")
    e.u64(len(s["objects"]))
    for o in s["objects"]:
        e.object(o)
    groups = sorted(s["groups"].values(), key=lambda g: g["id"])
    e.u64(len(groups))
    for g in groups:
        e.group(g)
    e.u32(s["next_group"])
    e.u8(1 if s["exported"] else 0)
    for stack in ("undo", "redo"):  # oldest first
        e.u64(len(s[stack]))
        for p in s[stack]:
            e.b += patch_digest(p)
    return bytes(e.b)


def state_hash(s):
    return blake3.blake3(encode_state(s)).hexdigest()


def journal_hashes(path):
    """seq -> state_hash of the edit events, and (seq, state_hash, state) of the snapshots."""
    events, snapshots = {}, []
    with open(path, "rb") as f:
        for _schema, channel, message in make_reader(f).iter_messages():
            if channel.topic == "/tandem/edit":
                ev = json.loads(message.data)
                events[ev["seq"]] = ev["state_hash"]
            elif channel.topic == "/tandem/snapshot":
                snap = json.loads(message.data)
                snapshots.append((snap["seq"], snap["state_hash"], snap["state"]))
    return events, snapshots


def check(journal, states):
    events, snapshots = journal_hashes(journal)
    checked = 0
    with open(states) as f:
        lines = [json.loads(line) for line in f if line.strip()]
    seqs = [entry["seq"] for entry in lines]
    if seqs != list(range(len(events) + 1)):
        sys.exit(f"{states}: the states are for seqs {seqs[:3]}..., not 0..{len(events)}")
    for entry in lines:
        seq = entry["seq"]
        if seq == 0:
            continue
        ours = state_hash(entry["state"])
        if ours != events[seq]:
            sys.exit(f"{journal}: seq {seq}: the Python hash {ours} differs from the journal's {events[seq]}")
        checked += 1
    for seq, recorded, state in snapshots:
        ours = state_hash(state)
        if ours != recorded:
            sys.exit(f"{journal}: snapshot at seq {seq}: the Python hash {ours} differs from the recorded {recorded}")
    print(json.dumps({"events": len(events), "seqs_checked": checked, "snapshots_checked": len(snapshots), "initial": state_hash(lines[0]["state"])}))


def main():
    if len(sys.argv) == 2 and sys.argv[1] == "hash":
        state = json.load(sys.stdin)
        enc = encode_state(state)
        digests = [patch_digest(p).hex() for p in state["undo"] + state["redo"]]
        print(json.dumps({"encoding_hex": enc.hex(), "length": len(enc), "patch_digests": digests, "hash": state_hash(state)}))
    elif len(sys.argv) == 4 and sys.argv[1] == "check":
        check(sys.argv[2], sys.argv[3])
    else:
        sys.exit(__doc__)


if __name__ == "__main__":
    main()
