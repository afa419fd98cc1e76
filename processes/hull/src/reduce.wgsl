// Spatial-hash reduction: the extreme point of every grid cell along -x, +x, -y, +y, -z, +z.
//
// Coordinates arrive as the bits of f64 values (lo, hi words; -0.0 canonicalised to +0.0 by
// the host), turned into order-preserving 64-bit keys here, so the comparison is exact and
// matches the CPU's f64 comparison bit for bit. WGSL has only 32-bit atomics, so the 64-bit
// minimum is found in three passes: the high words, then the low words among points whose high
// word won, then the smallest index among points whose whole key won (the CPU keeps the first
// of equal extremes, which is the smallest index). A maximum is a minimum of the inverted key.

struct Params {
    n: u32,
    row: u32, // invocations per row of the 2D dispatch
    _pad0: u32,
    _pad1: u32,
};

@group(0) @binding(0) var<storage, read> coords: array<u32>; // 6 words per point
@group(0) @binding(1) var<storage, read> cell: array<u32>;
@group(0) @binding(2) var<storage, read_write> best_hi: array<atomic<u32>>;
@group(0) @binding(3) var<storage, read_write> best_lo: array<atomic<u32>>;
@group(0) @binding(4) var<storage, read_write> best_idx: array<atomic<u32>>;
@group(0) @binding(5) var<uniform> params: Params;

// Key (lo, hi) of coordinate `axis` of point `i`; inverted for the maximum side.
fn key(i: u32, slot: u32) -> vec2<u32> {
    let axis = slot / 2u;
    let lo = coords[6u * i + 2u * axis];
    let hi = coords[6u * i + 2u * axis + 1u];
    var k: vec2<u32>;
    if ((hi & 0x80000000u) != 0u) {
        k = vec2<u32>(~lo, ~hi);
    } else {
        k = vec2<u32>(lo, hi ^ 0x80000000u);
    }
    if ((slot & 1u) == 1u) {
        k = ~k;
    }
    return k;
}

fn index(g: vec3<u32>) -> u32 {
    return g.x + g.y * params.row;
}

@compute @workgroup_size(256)
fn pass_hi(@builtin(global_invocation_id) g: vec3<u32>) {
    let i = index(g);
    if (i >= params.n) { return; }
    let c = cell[i];
    for (var s = 0u; s < 6u; s++) {
        atomicMin(&best_hi[6u * c + s], key(i, s).y);
    }
}

@compute @workgroup_size(256)
fn pass_lo(@builtin(global_invocation_id) g: vec3<u32>) {
    let i = index(g);
    if (i >= params.n) { return; }
    let c = cell[i];
    for (var s = 0u; s < 6u; s++) {
        let k = key(i, s);
        if (k.y == atomicLoad(&best_hi[6u * c + s])) {
            atomicMin(&best_lo[6u * c + s], k.x);
        }
    }
}

@compute @workgroup_size(256)
fn pass_idx(@builtin(global_invocation_id) g: vec3<u32>) {
    let i = index(g);
    if (i >= params.n) { return; }
    let c = cell[i];
    for (var s = 0u; s < 6u; s++) {
        let k = key(i, s);
        if (k.y == atomicLoad(&best_hi[6u * c + s]) && k.x == atomicLoad(&best_lo[6u * c + s])) {
            atomicMin(&best_idx[6u * c + s], i);
        }
    }
}
