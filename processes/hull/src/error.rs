//! Errors of the hull library.

use std::fmt;

/// Why a point set has no full-dimensional (3D) convex hull.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Degeneracy {
    /// No points at all.
    Empty,
    /// All points coincide (affine dimension 0).
    Coincident,
    /// All points lie on one line (affine dimension 1).
    Collinear,
    /// All points lie in one plane (affine dimension 2); this includes any set of three points.
    Coplanar,
}

impl Degeneracy {
    /// Affine dimension of the point set (`-1` for an empty set).
    pub fn dimension(self) -> i32 {
        match self {
            Self::Empty => -1,
            Self::Coincident => 0,
            Self::Collinear => 1,
            Self::Coplanar => 2,
        }
    }
}

impl fmt::Display for Degeneracy {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let s = match self {
            Self::Empty => "no points",
            Self::Coincident => "all points coincide",
            Self::Collinear => "all points are collinear",
            Self::Coplanar => "all points are coplanar",
        };
        f.write_str(s)
    }
}

/// Errors of hull computation, queries and point files.
#[derive(Debug, thiserror::Error)]
pub enum HullError {
    /// An input coordinate is NaN or infinite.
    #[error("point {index} is not finite: [{}, {}, {}]", .point[0], .point[1], .point[2])]
    NonFinite {
        /// Index of the offending point in the input.
        index: usize,
        /// Its coordinates.
        point: [f64; 3],
    },
    /// The input has no 3D hull (exact mode); padded mode never reports this for a positive radius.
    #[error("degenerate hull: {0} (affine dimension {dim})", dim = .0.dimension())]
    Degenerate(Degeneracy),
    /// More points than 32-bit indices can address.
    #[error("too many points: {0}")]
    TooManyPoints(usize),
    /// A parameter is out of range (negative padding, zero cell size, ...).
    #[error("invalid parameter: {0}")]
    InvalidParameter(String),
    /// A group tree problem: unknown child, cycle, duplicate group id.
    #[error("group tree: {0}")]
    GroupTree(String),
    /// A point or mesh file could not be read or written.
    #[error("{path}: {message}")]
    File {
        /// The file.
        path: String,
        /// What went wrong.
        message: String,
    },
    /// A point or mesh file could not be read or written.
    #[error("{path}: {source}")]
    FileIo {
        /// The file.
        path: String,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// An I/O error.
    #[error("I/O: {0}")]
    Io(#[from] std::io::Error),
    /// The GPU path failed (no adapter, device lost, buffer mapping failed).
    #[error("GPU: {0}")]
    Gpu(String),
    /// An invariant of the algorithm failed; this is a bug, reported instead of panicking.
    #[error("internal error: {0}")]
    Internal(&'static str),
}
