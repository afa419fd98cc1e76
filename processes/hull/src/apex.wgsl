// Apex search for the GPU Quickhull rounds (see apex.rs).
//
// Every candidate point is tested against every face plane of the current polytope. Points
// certainly strictly inside every plane (value below minus the plane's proven error bound) are
// culled: they cannot be hull vertices. Every other point is assigned to the face it is
// farthest outside of (if it is certainly outside one), and each face's apex, its farthest
// assigned point, is found with two 32-bit atomic passes: the largest distance (the bits of a
// positive f32 order like the value), then the smallest candidate index at that distance.
//
// Coordinates are centred and scaled by a power of two on the host, so every value is O(1)
// and f32 rounding (and flushing subnormals) stays inside the host's error bound.

struct Params {
    n: u32,
    row: u32, // invocations per row of the 2D dispatch
    faces: u32,
    _pad: u32,
};

const CULLED: u32 = 0xffffffffu;
const UNASSIGNED: u32 = 0xfffffffeu;

@group(0) @binding(0) var<storage, read> points: array<vec4<f32>>;
@group(0) @binding(1) var<storage, read> planes: array<vec4<f32>>; // outward normal, offset
@group(0) @binding(2) var<storage, read> thr: array<f32>;
@group(0) @binding(3) var<storage, read_write> assign: array<u32>;
@group(0) @binding(4) var<storage, read_write> dist: array<f32>;
@group(0) @binding(5) var<storage, read_write> face_best: array<atomic<u32>>;
@group(0) @binding(6) var<storage, read_write> face_idx: array<atomic<u32>>;
@group(0) @binding(7) var<uniform> params: Params;

fn index(g: vec3<u32>) -> u32 {
    return g.x + g.y * params.row;
}

@compute @workgroup_size(256)
fn classify(@builtin(global_invocation_id) g: vec3<u32>) {
    let i = index(g);
    if (i >= params.n) { return; }
    let q = points[i].xyz;
    var inside = true;
    var best_f = UNASSIGNED;
    var best_d = 0.0;
    for (var f = 0u; f < params.faces; f++) {
        let pl = planes[f];
        let d = dot(pl.xyz, q) - pl.w;
        let t = thr[f];
        if (d >= -t) {
            inside = false;
        }
        if (d > t && d > best_d) {
            best_d = d;
            best_f = f;
        }
    }
    if (inside) {
        assign[i] = CULLED;
        return;
    }
    assign[i] = best_f;
    dist[i] = best_d;
    if (best_f != UNASSIGNED) {
        atomicMax(&face_best[best_f], bitcast<u32>(best_d));
    }
}

@compute @workgroup_size(256)
fn apex(@builtin(global_invocation_id) g: vec3<u32>) {
    let i = index(g);
    if (i >= params.n) { return; }
    let f = assign[i];
    if (f >= UNASSIGNED) { return; }
    if (bitcast<u32>(dist[i]) == atomicLoad(&face_best[f])) {
        atomicMin(&face_idx[f], i);
    }
}
