//! Exact 3D Quickhull with conflict lists.
//!
//! Every visibility decision goes through the exact orientation predicate (a float filter with
//! a proven error bound, then exact parallelograms and a bounded double-double evaluation, in
//! front of Shewchuk's adaptive `orient3d`; see `predicates`), so the result is the exact
//! convex hull of the f64 input: its vertices are exactly the extreme points of the input (one
//! representative for duplicates), its triangles are outward oriented and non-degenerate, and
//! it is a closed 2-manifold. Faces seen edge-on by a new apex are replaced together with the
//! visible ones, which keeps triangles non-degenerate on coplanar and grid-like inputs.

use crate::error::{Degeneracy, HullError};
use glam::DVec3;
use tandem_journal::Aabb;

const NONE: u32 = u32::MAX;

mod builder;
mod polytope;
mod prefilter;

pub use polytope::{Hull, Plane};
#[cfg(feature = "gpu")]
pub(crate) use prefilter::extreme_indices;
pub(crate) use prefilter::PREFILTER_MIN_POINTS;
use builder::{alive_faces, initial_simplex, non_extreme_vertices, Builder};
use prefilter::prefilter;

/// Checks that every coordinate is finite.
pub(crate) fn check_finite(points: &[DVec3]) -> Result<(), HullError> {
    if points.len() >= NONE as usize {
        return Err(HullError::TooManyPoints(points.len()));
    }
    for (index, p) in points.iter().enumerate() {
        if !p.is_finite() {
            return Err(HullError::NonFinite {
                index,
                point: p.to_array(),
            });
        }
    }
    Ok(())
}

/// The exact convex hull of `points`.
///
/// Fails with [`HullError::NonFinite`] on NaN or infinite coordinates and with
/// [`HullError::Degenerate`] when the points do not span 3D (fewer than four points, or all
/// coincident, collinear or coplanar).
pub fn try_convex_hull(points: &[DVec3]) -> Result<Hull, HullError> {
    try_convex_hull_by(points, hull_indices)
}

/// [`try_convex_hull`] with the index computation supplied (CPU, or the GPU's apex rounds):
/// `indices` gets finite points whose coordinate products stay in range and returns the hull
/// vertices (ascending input indices) and faces, as [`hull_of_subset`] does.
pub(crate) fn try_convex_hull_by(
    points: &[DVec3],
    indices: impl FnOnce(&[DVec3]) -> Result<(Vec<u32>, Vec<[u32; 3]>), HullError>,
) -> Result<Hull, HullError> {
    check_finite(points)?;
    if points.is_empty() {
        return Err(HullError::Degenerate(Degeneracy::Empty));
    }
    let max_abs = points
        .iter()
        .fold(0.0f64, |m, p| m.max(p.abs().max_element()));
    // Products of three coordinate differences must neither overflow nor underflow: rescale
    // by a power of two (exact, so every orientation sign is unchanged) when needed.
    let k = if max_abs > 2f64.powi(150) || (max_abs < 2f64.powi(-150) && max_abs > 0.0) {
        -max_abs.log2().floor() as i32
    } else {
        0
    };
    if k == 0 {
        let (input_index, faces) = indices(points)?;
        let vertices = input_index.iter().map(|&i| points[i as usize]).collect();
        return Ok(Hull::from_parts(vertices, input_index, faces));
    }
    let factor = 2f64.powi(k);
    let scaled_pts: Vec<DVec3> = points.iter().map(|&p| p * factor).collect();
    let (input_index, faces) = indices(&scaled_pts)?;
    let vertices = input_index.iter().map(|&i| points[i as usize]).collect();
    let scaled = input_index
        .iter()
        .map(|&i| scaled_pts[i as usize])
        .collect();
    Ok(Hull::from_parts_scaled(
        vertices,
        Some((scaled, k)),
        input_index,
        faces,
    ))
}

/// Hull vertices (ascending input indices) and faces (indices into that vertex list) of
/// finite points whose coordinate products stay in range.
fn hull_indices(points: &[DVec3]) -> Result<(Vec<u32>, Vec<[u32; 3]>), HullError> {
    let subset = if points.len() >= PREFILTER_MIN_POINTS {
        prefilter(points)?
    } else {
        None
    };
    hull_of_subset(points, subset)
}

pub(crate) fn l1_extent(pts: &[DVec3]) -> f64 {
    let ext = Aabb::from_points(pts).size();
    (ext.x + ext.y + ext.z) * (1.0 + 1e-12)
}

/// The hull of `points[subset]` (all points when `None`), as input indices and faces.
pub(crate) fn hull_of_subset(
    points: &[DVec3],
    mut subset: Option<Vec<u32>>,
) -> Result<(Vec<u32>, Vec<[u32; 3]>), HullError> {
    for _round in 0..3 {
        let owned;
        let pts: &[DVec3] = match &subset {
            Some(s) => {
                owned = s.iter().map(|&i| points[i as usize]).collect::<Vec<_>>();
                &owned
            }
            None => points,
        };
        let extent_l1 = l1_extent(pts);
        if !extent_l1.is_finite() {
            return Err(HullError::InvalidParameter(
                "coordinate range overflows f64".into(),
            ));
        }
        let simplex = initial_simplex(pts)?;
        let mut b = Builder::new(pts, extent_l1);
        b.init(simplex)?;
        b.run()?;
        let (faces, planes) = alive_faces(&b);
        b.recycle();
        let flat = non_extreme_vertices(pts, &faces, &planes);
        let to_input = |i: u32| match &subset {
            Some(s) => s[i as usize],
            None => i,
        };
        if flat.iter().any(|&f| f) {
            let mut used = vec![false; pts.len()];
            for f in &faces {
                for &v in f {
                    used[v as usize] = true;
                }
            }
            let next: Vec<u32> = (0..pts.len() as u32)
                .filter(|&i| used[i as usize] && !flat[i as usize])
                .map(to_input)
                .collect();
            subset = Some(next);
            continue;
        }
        // Compact vertices, ascending by input index.
        let mut remap = vec![NONE; pts.len()];
        for f in &faces {
            for &v in f {
                remap[v as usize] = 0;
            }
        }
        let mut input_index = Vec::new();
        for (i, r) in remap.iter_mut().enumerate() {
            if *r == 0 {
                *r = input_index.len() as u32;
                input_index.push(to_input(i as u32));
            }
        }
        let faces = faces
            .iter()
            .map(|f| {
                [
                    remap[f[0] as usize],
                    remap[f[1] as usize],
                    remap[f[2] as usize],
                ]
            })
            .collect();
        return Ok((input_index, faces));
    }
    Err(HullError::Internal(
        "non-extreme vertices persisted after re-hull",
    ))
}
