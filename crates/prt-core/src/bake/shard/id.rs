//! Which points a shard owns ([`Shard`]), and why a shard or a set of shards is refused
//! ([`ShardError`]).

use serde::{Deserialize, Serialize};

/// Shard `index` of `count`: the points `p % count == index`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

impl Shard {
    /// The whole bake as one shard.
    pub const ALL: Shard = Shard { index: 0, count: 1 };

    /// Shard `index` of `count`; needs `index < count`.
    pub fn new(index: usize, count: usize) -> Result<Self, ShardError> {
        if count == 0 || index >= count {
            return Err(ShardError::BadIndex { index, count });
        }
        Ok(Shard { index, count })
    }

    /// True if point `p` belongs to this shard.
    pub fn contains(&self, p: usize) -> bool {
        p % self.count == self.index
    }

    /// This shard's points among `points`, increasing.
    pub fn points(&self, points: usize) -> impl Iterator<Item = usize> {
        (self.index..points).step_by(self.count)
    }

    /// Number of this shard's points among `points`.
    pub fn len(&self, points: usize) -> usize {
        points.saturating_sub(self.index).div_ceil(self.count)
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

/// A shard result that does not belong to the bake, or a set of shards that is not one complete
/// split (see [`crate::bake::shard`]).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ShardError {
    /// `index` not below `count` (or `count` zero).
    #[error("shard {index}/{count}: need 0 <= index < count")]
    BadIndex { index: usize, count: usize },
    /// Made for another bake: other point or coefficient counts.
    #[error(
        "shard {shard}: made for {points} points x {coefficients} coefficients, the bake has {expected_points} x {expected_coefficients}"
    )]
    ForeignBake {
        shard: Shard,
        points: usize,
        coefficients: usize,
        expected_points: usize,
        expected_coefficients: usize,
    },
    /// Not one direct result per point of the shard.
    #[error("shard {shard}: {got} point results, expected {expected}")]
    PointCount {
        shard: Shard,
        got: usize,
        expected: usize,
    },
    /// Not one glossy result per point of the shard (or glossy results where none belong).
    #[error("shard {shard}: {got} glossy results, expected {expected}")]
    GlossyCount {
        shard: Shard,
        got: usize,
        expected: usize,
    },
    /// A point's transfer or standard error of the wrong length.
    #[error("shard {shard}: point {point}: transfer of the wrong length")]
    TransferLength { shard: Shard, point: usize },
    /// A point's transfer or standard error with a NaN or infinity.
    #[error("shard {shard}: point {point}: non-finite transfer")]
    NonFiniteTransfer { shard: Shard, point: usize },
    /// A bounce hit on a triangle the mesh does not have.
    #[error(
        "shard {shard}: point {point}: bounce hit on triangle {triangle}, the mesh has {triangles}"
    )]
    BadBounceHit {
        shard: Shard,
        point: usize,
        triangle: u32,
        triangles: usize,
    },
    /// A point's bounce-hit replicate offsets out of order or not covering its hits, or more
    /// hits than samples.
    #[error("shard {shard}: point {point}: bounce hit replicate offsets are invalid")]
    BadBounceOffsets { shard: Shard, point: usize },
    /// A point's glossy matrices of the wrong size or not finite.
    #[error("shard {shard}: point {point}: glossy matrices of the wrong size or not finite")]
    BadGlossy { shard: Shard, point: usize },
    /// [`Bake::finish`](crate::bake::Bake::finish) given no shard at all.
    #[error("bake: no shards to finish")]
    NoShards,
    /// Shards of different splits (`count` is the first shard's).
    #[error("shard {shard} does not belong to a {count}-way split")]
    OtherSplit { shard: Shard, count: usize },
    /// The same shard twice.
    #[error("shard {shard} given twice")]
    Duplicate { shard: Shard },
    /// A shard of the split not given.
    #[error("shard {index}/{count} is missing")]
    Missing { index: usize, count: usize },
}
