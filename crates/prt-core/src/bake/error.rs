//! What can go wrong in a bake, as values a caller can match: [`BakeError`], with the mesh
//! validation failures in [`MeshError`] and the refused shard sets in [`ShardError`].
//!
//! Every error is found before any ray is traced (settings and mesh in [`Bake::new`] and
//! [`BakeMesh::from_parts`], shards before the solve in [`Bake::finish`]); the messages name the
//! setting, the vertex, triangle or point, or the shard concerned.
//!
//! [`Bake::new`]: crate::bake::Bake::new
//! [`Bake::finish`]: crate::bake::Bake::finish
//! [`BakeMesh::from_parts`]: crate::bake::BakeMesh::from_parts

use crate::bake::shard::id::ShardError;
use crate::sh::ShError;

/// An error of the bake.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BakeError {
    /// A setting out of its range. `setting` names the [`BakeSettings`](crate::bake::BakeSettings)
    /// field (`"bands"`, `"replicates"`, `"samples"`, `"solver"`, `"plane_tolerance"`);
    /// `reason` says what is wrong with the value.
    #[error("bake: {reason}")]
    BadSetting {
        setting: &'static str,
        reason: String,
    },
    /// The mesh data given to [`BakeMesh::from_parts`](crate::bake::BakeMesh::from_parts).
    #[error(transparent)]
    Mesh(#[from] MeshError),
    /// A shard result that does not fit the bake, or an incomplete set of shards.
    #[error(transparent)]
    Shard(#[from] ShardError),
    /// An error of the SH layer (band count, coefficient lengths).
    #[error(transparent)]
    Sh(#[from] ShError),
    /// Transfer values that do not fill their layout (a bug of the bake).
    #[error("bake output: {0}")]
    Transfer(#[from] crate::transfer::TransferError),
}

/// Which normal of a mesh is bad.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NormalAt {
    /// A per-vertex normal.
    Vertex(usize),
    /// A per-face-corner normal.
    Corner { triangle: usize, corner: usize },
}

impl std::fmt::Display for NormalAt {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            NormalAt::Vertex(v) => write!(f, "vertex {v}"),
            NormalAt::Corner { triangle, corner } => {
                write!(f, "triangle {triangle} corner {corner}")
            }
        }
    }
}

/// Mesh data a bake refuses, naming the element (see
/// [`BakeMesh::from_parts`](crate::bake::BakeMesh::from_parts)).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MeshError {
    /// More vertices than a `u32` index can address.
    #[error("mesh: {vertices} vertices exceed the u32 index range")]
    TooManyVertices { vertices: usize },
    /// A vertex with a NaN or infinite coordinate.
    #[error("mesh: vertex {vertex} has a non-finite position {position:?}")]
    NonFinitePosition { vertex: usize, position: [f32; 3] },
    /// A triangle referring to a vertex the mesh does not have.
    #[error(
        "mesh: triangle {triangle} has vertex index {index}, but the mesh has {vertices} vertices"
    )]
    IndexOutOfRange {
        triangle: usize,
        index: u32,
        vertices: usize,
    },
    /// Per-vertex normals not one per vertex.
    #[error("mesh: {got} vertex normals for {expected} vertices")]
    VertexNormalCount { got: usize, expected: usize },
    /// Per-corner normals not one triple per triangle.
    #[error("mesh: {got} face-corner normal triples for {expected} triangles")]
    CornerNormalCount { got: usize, expected: usize },
    /// A zero or non-finite normal.
    #[error("mesh: {at} normal {normal:?} is zero or not finite")]
    BadNormal { at: NormalAt, normal: [f32; 3] },
    /// Albedo values not one per element of their kind (`kind` is `"constant"`, `"per-vertex"`
    /// or `"per-face"`).
    #[error("mesh: {got} {kind} albedo values, expected {expected}")]
    AlbedoCount {
        kind: &'static str,
        got: usize,
        expected: usize,
    },
    /// An albedo value outside `[0, 1]` or not finite; `index` is its vertex or face (0 for a
    /// constant).
    #[error("mesh: {kind} albedo #{index} {value:?} is outside [0, 1] or not finite")]
    BadAlbedo {
        kind: &'static str,
        index: usize,
        value: [f64; 3],
    },
}
