//! The prefilter of large inputs: points strictly inside the polytope of extremes along fixed
//! directions are dropped before the hull is built.

use glam::DVec3;

use super::{hull_of_subset, l1_extent};
use crate::error::HullError;
use crate::predicates::PlaneFilter;
use tandem_journal::Aabb;

#[cfg(feature = "gpu")]
/// The extreme points of `points` (all of them, not a sample) along the 26 prefilter
/// directions, as ascending input indices without repeats: they span a polytope inside the
/// hull.
pub(crate) fn extreme_indices(points: &[DVec3]) -> Vec<u32> {
    extremes_of_sample(points, 1)
}

/// The extremes along the prefilter directions of every `stride`-th point.
fn extremes_of_sample(points: &[DVec3], stride: usize) -> Vec<u32> {
    let dirs = PREFILTER_DIRECTIONS.map(DVec3::from_array);
    let mut lo = [(f64::INFINITY, 0u32); 13];
    let mut hi = [(f64::NEG_INFINITY, 0u32); 13];
    for (i, p) in points.iter().enumerate().step_by(stride) {
        for k in 0..13 {
            let d = dirs[k].dot(*p);
            if d < lo[k].0 {
                lo[k] = (d, i as u32);
            }
            if d > hi[k].0 {
                hi[k] = (d, i as u32);
            }
        }
    }
    let mut ext: Vec<u32> = lo.iter().chain(hi.iter()).map(|e| e.1).collect();
    ext.sort_unstable();
    ext.dedup();
    ext
}

/// Inputs at least this large first discard points strictly inside the hull of extremes.
pub(crate) const PREFILTER_MIN_POINTS: usize = 4096;

/// Number of points sampled for the prefilter's extremes.
const PREFILTER_SAMPLE: usize = 1 << 16;

/// Directions whose extreme points span the prefilter polytope.
const PREFILTER_DIRECTIONS: [[f64; 3]; 13] = [
    [1.0, 0.0, 0.0],
    [0.0, 1.0, 0.0],
    [0.0, 0.0, 1.0],
    [1.0, 1.0, 0.0],
    [1.0, -1.0, 0.0],
    [1.0, 0.0, 1.0],
    [1.0, 0.0, -1.0],
    [0.0, 1.0, 1.0],
    [0.0, 1.0, -1.0],
    [1.0, 1.0, 1.0],
    [1.0, 1.0, -1.0],
    [1.0, -1.0, 1.0],
    [-1.0, 1.0, 1.0],
];

/// Akl–Toussaint style culling: the hull of the extreme points in 26 directions lies inside
/// the final hull, so points certainly strictly inside it (float filter with a proven error
/// bound, no exact fallback needed) cannot be hull vertices. Returns the indices kept, or
/// `None` when the extremes are degenerate.
pub(super) fn prefilter(points: &[DVec3]) -> Result<Option<Vec<u32>>, HullError> {
    // Any subset of the input spans a polytope inside the hull: a strided sample's extremes
    // are nearly as good as the full set's at a fraction of the cost.
    let ext = extremes_of_sample(points, (points.len() / PREFILTER_SAMPLE).max(1));
    let (vert, faces) = match hull_of_subset(points, Some(ext)) {
        Ok(h) => h,
        Err(HullError::Degenerate(_)) => return Ok(None),
        Err(e) => return Err(e),
    };
    let extent_l1 = l1_extent(points);
    let planes: Vec<PlaneFilter> = faces
        .iter()
        .map(|f| {
            let [a, b, c] = f.map(|v| points[vert[v as usize] as usize]);
            PlaneFilter::new(a, b, c, extent_l1)
        })
        .collect();
    // An axis-aligned box certainly strictly inside the polytope: points in it are discarded
    // with six comparisons.
    let inside = |q: DVec3| planes.iter().all(|pl| pl.eval(q) < -pl.err);
    let centre = vert
        .iter()
        .fold(DVec3::ZERO, |s, &v| s + points[v as usize])
        / vert.len() as f64;
    let Aabb { lo: blo, hi: bhi } = Aabb::from_points(points);
    let half = (bhi - blo) * 0.5;
    let corners_inside = |t: f64| {
        (0..8).all(|k| {
            let sign = DVec3::new(
                if k & 1 == 0 { -1.0 } else { 1.0 },
                if k & 2 == 0 { -1.0 } else { 1.0 },
                if k & 4 == 0 { -1.0 } else { 1.0 },
            );
            inside(centre + sign * half * t)
        })
    };
    let (mut t_in, mut t_out) = (0.0, 1.0);
    if !inside(centre) {
        t_out = 0.0;
    }
    for _ in 0..24 {
        let t = 0.5 * (t_in + t_out);
        if corners_inside(t) {
            t_in = t;
        } else {
            t_out = t;
        }
    }
    let (box_lo, box_hi) = if t_in > 0.0 {
        (centre - half * t_in, centre + half * t_in)
    } else {
        (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY))
    };
    // Planes in structure-of-arrays form, padded to a multiple of four with planes that
    // reject nothing, evaluated as `n·p - offset` (vectorisable). The threshold adds the
    // rounding of that form (|n|₁·max|p| terms) to the filter's bound.
    let max_abs = blo.abs().max(bhi.abs()).max_element();
    let lanes = planes.len().div_ceil(4) * 4;
    let (mut nx, mut ny, mut nz, mut off, mut thr) = (
        vec![0.0; lanes],
        vec![0.0; lanes],
        vec![0.0; lanes],
        vec![1.0; lanes],
        vec![0.0; lanes],
    );
    for (k, pl) in planes.iter().enumerate() {
        let n = pl.normal;
        nx[k] = n.x;
        ny[k] = n.y;
        nz[k] = n.z;
        off[k] = n.dot(pl.a);
        let n1 = n.x.abs() + n.y.abs() + n.z.abs();
        thr[k] = (pl.err + 16.0 * f64::EPSILON * n1 * max_abs) * (1.0 + 1e-9);
    }
    let mut keep = Vec::new();
    for (i, p) in points.iter().enumerate() {
        if p.cmpge(box_lo).all() && p.cmple(box_hi).all() {
            continue;
        }
        let mut outside = false;
        for k in (0..lanes).step_by(4) {
            let mut any = false;
            for j in k..k + 4 {
                let d = nx[j] * p.x + ny[j] * p.y + nz[j] * p.z - off[j];
                any |= d >= -thr[j];
            }
            if any {
                outside = true;
                break;
            }
        }
        if outside {
            keep.push(i as u32);
        }
    }
    Ok(Some(keep))
}
