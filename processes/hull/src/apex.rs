//! Exact convex hulls with the apex search on the GPU (wgpu, `apex.wgsl`).
//!
//! Quickhull's expensive part on large inputs is testing every point against the faces of a
//! growing polytope and finding each face's apex (its farthest outside point). Here that runs
//! in rounds on the GPU:
//!
//! 1. the polytope starts as the exact hull of the input's extreme points along 26 directions;
//! 2. every remaining candidate is tested against every face in f32 with a proven error bound:
//!    a point certainly strictly inside every face plane is culled (it lies strictly inside a
//!    polytope spanned by input points, so it is no hull vertex); each other point is assigned
//!    to the face it is certainly farthest outside of, and each face's apex is found with
//!    32-bit atomics;
//! 3. the apexes join the polytope (its exact hull is recomputed on the CPU, a small set), and
//!    the next round tests the survivors against the new faces.
//!
//! The rounds stop when few candidates remain or a round culls little; the CPU's exact
//! Quickhull then finishes on the survivors plus the polytope's vertices. Culling is
//! conservative and every decision that shapes the result is the CPU's exact predicate, so the
//! result is the exact hull: the same vertices (the input's extreme points) and the same
//! volume as [`crate::try_convex_hull`]. Where several extreme points are coplanar the
//! triangulation of that facet may differ, since the points reach Quickhull in another order.

use glam::DVec3;
use wgpu::util::DeviceExt;

use crate::error::HullError;
use crate::gpu::GpuContext;
use crate::predicates::PlaneFilter;
use crate::quickhull::{
    extreme_indices, hull_of_subset, l1_extent, try_convex_hull_by, Hull, PREFILTER_MIN_POINTS,
};

/// The most GPU rounds before the CPU finishes.
const MAX_ROUNDS: usize = 4;

/// A round that culls less than this fraction of its candidates ends the rounds.
const MIN_CULLED_FRACTION: f64 = 0.125;

/// f32's unit roundoff.
const EPS32: f64 = 1.0 / 16_777_216.0;

const CULLED: u32 = u32::MAX;

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct Params {
    n: u32,
    row: u32,
    faces: u32,
    pad: u32,
}

/// What the GPU rounds did, for benchmarks and tests.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ApexStats {
    /// GPU rounds run.
    pub rounds: usize,
    /// Candidates at the start of each round.
    pub candidates: Vec<usize>,
    /// Faces of the polytope in each round.
    pub faces: Vec<usize>,
    /// Points the CPU's Quickhull finished with.
    pub final_points: usize,
}

impl GpuContext {
    /// The exact convex hull of `points` with the apex search on the GPU (see the module
    /// documentation): same vertices and volume as [`crate::try_convex_hull`], same errors.
    pub fn try_convex_hull(&self, points: &[DVec3]) -> Result<Hull, HullError> {
        self.try_convex_hull_stats(points).map(|(h, _)| h)
    }

    /// [`GpuContext::try_convex_hull`], also returning what the rounds did.
    pub fn try_convex_hull_stats(&self, points: &[DVec3]) -> Result<(Hull, ApexStats), HullError> {
        let mut stats = ApexStats::default();
        let hull = try_convex_hull_by(points, |pts| self.hull_indices(pts, &mut stats))?;
        Ok((hull, stats))
    }

    /// Hull vertices (ascending input indices) and faces of finite, in-range points.
    fn hull_indices(
        &self,
        pts: &[DVec3],
        stats: &mut ApexStats,
    ) -> Result<(Vec<u32>, Vec<[u32; 3]>), HullError> {
        if pts.len() < PREFILTER_MIN_POINTS {
            stats.final_points = pts.len();
            return hull_of_subset(pts, None);
        }
        let extent_l1 = l1_extent(pts);
        // Centre and power-of-two scale: the GPU sees coordinates in [-1, 1].
        let (lo, hi) = pts.iter().fold(
            (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
            |(lo, hi), &p| (lo.min(p), hi.max(p)),
        );
        let centre = (lo + hi) * 0.5;
        let reach = pts
            .iter()
            .fold(0.0f64, |m, &p| m.max((p - centre).abs().max_element()));
        if !(reach.is_finite() && reach > 0.0) {
            // all points coincide: the CPU reports the degeneracy
            stats.final_points = pts.len();
            return hull_of_subset(pts, None);
        }
        let scale = 2f64.powi(reach.log2().ceil() as i32);
        let mut polytope = extreme_indices(pts);
        let mut candidates: Vec<u32> = (0..pts.len() as u32).collect();
        for _ in 0..MAX_ROUNDS {
            let (vert, faces) = match hull_of_subset(pts, Some(polytope.clone())) {
                Ok(h) => h,
                // flat extremes: the whole input goes to the CPU, which decides
                Err(HullError::Degenerate(_)) => {
                    stats.final_points = pts.len();
                    return hull_of_subset(pts, None);
                }
                Err(e) => return Err(e),
            };
            stats.rounds += 1;
            stats.candidates.push(candidates.len());
            stats.faces.push(faces.len());
            let planes: Vec<[f32; 4]>;
            let thresholds: Vec<f32>;
            (planes, thresholds) = faces
                .iter()
                .map(|f| {
                    let [a, b, c] = f.map(|v| pts[vert[v as usize] as usize]);
                    gpu_plane(&PlaneFilter::new(a, b, c, extent_l1), centre, scale)
                })
                .unzip();
            let (assign, apex) = self.classify(pts, &candidates, centre, scale, &planes, &thresholds)?;
            let before = candidates.len();
            let survivors: Vec<u32> = candidates
                .iter()
                .zip(&assign)
                .filter(|(_, &a)| a != CULLED)
                .map(|(&i, _)| i)
                .collect();
            let mut grew = false;
            for &k in &apex {
                if (k as usize) < candidates.len() {
                    polytope.push(candidates[k as usize]);
                    grew = true;
                }
            }
            polytope.sort_unstable();
            polytope.dedup();
            candidates = survivors;
            let culled = before - candidates.len();
            if !grew
                || candidates.len() < PREFILTER_MIN_POINTS
                || (culled as f64) < MIN_CULLED_FRACTION * before as f64
            {
                break;
            }
        }
        let mut subset = candidates;
        subset.extend_from_slice(&polytope);
        subset.sort_unstable();
        subset.dedup();
        stats.final_points = subset.len();
        hull_of_subset(pts, Some(subset))
    }

    /// One GPU round: per candidate, `u32::MAX` when culled, else the face it was assigned to
    /// (or `u32::MAX - 1`); per face, the candidate position of its apex (or `u32::MAX`).
    fn classify(
        &self,
        pts: &[DVec3],
        candidates: &[u32],
        centre: DVec3,
        scale: f64,
        planes: &[[f32; 4]],
        thresholds: &[f32],
    ) -> Result<(Vec<u32>, Vec<u32>), HullError> {
        let n = u32::try_from(candidates.len()).map_err(|_| HullError::TooManyPoints(candidates.len()))?;
        let face_count = u32::try_from(planes.len()).map_err(|_| HullError::TooManyPoints(planes.len()))?;
        let coords: Vec<[f32; 4]> = candidates
            .iter()
            .map(|&i| {
                let q = (pts[i as usize] - centre) / scale;
                [q.x as f32, q.y as f32, q.z as f32, 0.0]
            })
            .collect();
        let d = &self.device;
        let init = |label: &str, contents: &[u8], usage: wgpu::BufferUsages| {
            d.create_buffer_init(&wgpu::util::BufferInitDescriptor { label: Some(label), contents, usage })
        };
        let read = wgpu::BufferUsages::STORAGE;
        let rw = wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC;
        let points_buf = init("points", bytemuck::cast_slice(&coords), read);
        let planes_buf = init("planes", bytemuck::cast_slice(planes), read);
        let thr_buf = init("thresholds", bytemuck::cast_slice(thresholds), read);
        let assign_buf = init("assign", bytemuck::cast_slice(&vec![0u32; candidates.len()]), rw);
        let dist_buf = init("dist", bytemuck::cast_slice(&vec![0f32; candidates.len()]), rw);
        let best_buf = init("face_best", bytemuck::cast_slice(&vec![0u32; planes.len()]), rw);
        let idx_buf = init("face_idx", bytemuck::cast_slice(&vec![u32::MAX; planes.len()]), rw);
        let (gx, gy, row) = self.dispatch_size(n);
        let params = Params { n, row, faces: face_count, pad: 0 };
        let uniform = init("params", bytemuck::bytes_of(&params), wgpu::BufferUsages::UNIFORM);
        let buffers = [&points_buf, &planes_buf, &thr_buf, &assign_buf, &dist_buf, &best_buf, &idx_buf, &uniform];
        let entries: Vec<wgpu::BindGroupEntry<'_>> = buffers
            .iter()
            .enumerate()
            .map(|(k, b)| wgpu::BindGroupEntry { binding: k as u32, resource: b.as_entire_binding() })
            .collect();
        let bind = d.create_bind_group(&wgpu::BindGroupDescriptor { label: Some("apex"), layout: &self.apex_layout, entries: &entries });
        let mut encoder = d.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("apex") });
        // One compute pass per phase: a pass boundary orders the storage writes.
        for pipeline in &self.apex_passes {
            let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some("apex"), timestamp_writes: None });
            pass.set_pipeline(pipeline);
            pass.set_bind_group(0, &bind, &[]);
            pass.dispatch_workgroups(gx, gy, 1);
        }
        let [assign, apex] = self.submit_and_read(encoder, [&assign_buf, &idx_buf])?;
        Ok((assign, apex))
    }
}

/// A face plane for the GPU, in the centred, scaled frame `q = (p - centre) / scale`: the
/// outward normal and offset in f32, and the threshold below which a value proves the point
/// strictly inside.
///
/// With `E(p) = n·(p - a)` the filter's float normal evaluated exactly, the filter guarantees
/// that the exact orientation differs from `E` by at most `err`. The GPU evaluates
/// `D = n̂·q - o` in f32 with `n̂ = n / s` (`s` a power of two, so `|n̂|₁ ≤ 1`) and
/// `o = n̂·(a - centre) / scale`, all of magnitude ≤ 1: the conversion of `q`, `n̂` and `o` to
/// f32 and the five f32 operations add at most ~13 units of f32 roundoff, and flushed
/// subnormals at most a few 2⁻¹²⁶. The threshold `err / (s·scale) + 64·ε₃₂ + 2⁻¹¹⁰` covers all
/// of it, so `D < -threshold` implies `E < -err`: the point is strictly inside.
fn gpu_plane(filter: &PlaneFilter, centre: DVec3, scale: f64) -> ([f32; 4], f32) {
    let n = filter.normal;
    let l1 = n.x.abs() + n.y.abs() + n.z.abs();
    let s = if l1 > 0.0 { 2f64.powi(l1.log2().ceil() as i32) } else { 1.0 };
    let nh = n / s;
    let o = nh.dot(filter.a - centre) / scale;
    let thr = filter.err / (s * scale) + 64.0 * EPS32 + 2f64.powi(-110);
    // round the threshold up into f32
    let t32 = (thr * (1.0 + 4.0 * EPS32)) as f32;
    ([nh.x as f32, nh.y as f32, nh.z as f32, o as f32], t32)
}
