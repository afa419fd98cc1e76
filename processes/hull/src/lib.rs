//! Tandem's hull library: exact and padded convex hulls, nested group hulls with an
//! incremental cache, and the queries the interaction grammar needs (ray, point inside,
//! objects inside a hull).

#[cfg(feature = "gpu")]
mod apex;
pub mod check;
mod error;
#[cfg(feature = "gpu")]
pub mod gpu;
mod group;
mod padded;
pub mod pointfile;
mod predicates;
pub mod process;
pub mod query;
mod quickhull;
mod rule;

#[cfg(feature = "gpu")]
pub use apex::ApexStats;
pub use error::{Degeneracy, HullError};
#[cfg(feature = "gpu")]
pub use gpu::{try_padded_hull_gpu, GpuContext};
pub use group::{
    GroupHull, GroupHullInput, GroupPadding, HullCache, HullSet, MemberGeometry,
};
pub use padded::{
    try_cluster, try_padded_hull, Clustering, PaddedHull, PaddingParams, SpherePolyhedron,
};
pub use query::{contains_point, objects_inside, ray_hull, Inside, ObjectPoints, RayHit};
pub use quickhull::{try_convex_hull, Hull, Plane};
pub use rule::{padding_from_metadata, padding_metadata, scene_padding, HullDigest, PaddingOverrides};
