//! Sharded bakes: the per-point pass of a bake split over processes or machines, then finished
//! in one place with output bit-identical to a single-process bake.
//!
//! # What a shard is
//! Shard `I/N` owns the bake points `p` with `p % N == I` (round robin rather than contiguous
//! blocks: point order follows the asset's vertex order, which is spatially coherent, so blocks
//! would give one shard a whole cavity and another an open floor; round robin spreads the cost).
//! [`Bake::run_shard`](crate::bake::Bake::run_shard) runs, for those points only, everything that
//! depends on nothing but the point itself:
//! - phase 1, the direct transfer (unit albedo), its standard error and the point's bounce row
//!   (hits), exactly as the single-process bake computes them (the samples of a point are seeded
//!   by `(seed, point, replicate)`, never by a thread or a shard);
//! - the glossy matrices when the bake does not interreflect (shadowed glossy needs nothing but
//!   the point's own samples).
//!
//! [`Bake::finish`](crate::bake::Bake::finish) puts the [`ShardResult`]s of all `N` shards back in
//! point order, then runs phase 2 (the interreflection solve, which couples every point) and
//! phase 3 for interreflected glossy (which gathers the solved transfer at the hit points). Both
//! are deterministic and sequential in their reductions, so the result equals
//! [`Bake::run`](crate::bake::Bake::run) bit for bit; `run` is itself `run_shard(0/1)` + `finish`.
//!
//! Timings of a finished bake: `direct` (and `glossy` for the shard-side part) are the sums of
//! the shards' wall times, `total` is the shards' totals plus the finish.

pub(crate) mod id;

use crate::bake::error::BakeError;
use crate::bake::pass::direct::PointDirect;
use crate::bake::pass::glossy::PointGlossy;
pub use id::{Shard, ShardError};

/// What one shard computed.
#[derive(Debug, Clone, PartialEq)]
pub struct ShardResult {
    pub shard: Shard,
    /// Bake points in the whole bake (not just this shard).
    pub points: usize,
    /// `bands²`.
    pub coefficients: usize,
    /// One per point of the shard, in increasing point order.
    pub direct: Vec<PointDirect>,
    /// Same points, when the glossy matrices are computed shard-side; empty otherwise.
    pub glossy: Vec<PointGlossy>,
    /// Wall seconds of the shard's direct and glossy passes, and of the whole shard.
    pub direct_seconds: f64,
    pub glossy_seconds: f64,
    pub total_seconds: f64,
    /// Peak resident bytes of the shard's process during its direct pass (0: not measured).
    pub direct_memory: u64,
}

impl ShardResult {
    /// Checks that this result fits a bake with `points` points, `coefficients` coefficients
    /// and `glossy_len` glossy entries per point computed shard-side (0: none), so that a
    /// damaged or foreign shard is refused with a message instead of a panic in the solve.
    pub fn check(
        &self,
        points: usize,
        coefficients: usize,
        glossy_len: usize,
        triangles: usize,
    ) -> Result<(), BakeError> {
        let shard = self.shard;
        if shard.count == 0 || shard.index >= shard.count {
            return Err(ShardError::BadIndex {
                index: shard.index,
                count: shard.count,
            }
            .into());
        }
        if self.points != points || self.coefficients != coefficients {
            return Err(ShardError::ForeignBake {
                shard,
                points: self.points,
                coefficients: self.coefficients,
                expected_points: points,
                expected_coefficients: coefficients,
            }
            .into());
        }
        let n = shard.len(points);
        if self.direct.len() != n {
            return Err(ShardError::PointCount {
                shard,
                got: self.direct.len(),
                expected: n,
            }
            .into());
        }
        let want_glossy = if glossy_len > 0 { n } else { 0 };
        if self.glossy.len() != want_glossy {
            return Err(ShardError::GlossyCount {
                shard,
                got: self.glossy.len(),
                expected: want_glossy,
            }
            .into());
        }
        let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
        for (point, d) in shard.points(points).zip(&self.direct) {
            if d.transfer.len() != coefficients
                || !(d.std_error.is_empty() || d.std_error.len() == coefficients)
            {
                return Err(ShardError::TransferLength { shard, point }.into());
            }
            if !finite(&d.transfer) || !finite(&d.std_error) {
                return Err(ShardError::NonFiniteTransfer { shard, point }.into());
            }
            if d.replicate_deviation.len() % coefficients.max(1) != 0
                || !(d.replicate_scale.is_finite() && d.replicate_scale >= 0.0)
            {
                return Err(ShardError::TransferLength { shard, point }.into());
            }
            let offsets = &d.hit_offsets;
            let bad_offsets = if offsets.is_empty() {
                !d.hits.is_empty()
            } else {
                offsets[0] != 0
                    || offsets[offsets.len() - 1] as usize != d.hits.len()
                    || offsets.windows(2).any(|w| w[0] > w[1])
            };
            if bad_offsets {
                return Err(ShardError::BadBounceOffsets { shard, point }.into());
            }
            if d.hits.len() > d.samples {
                return Err(ShardError::BadBounceOffsets { shard, point }.into());
            }
            if let Some(h) = d.hits.iter().find(|h| h.tri as usize >= triangles) {
                return Err(ShardError::BadBounceHit {
                    shard,
                    point,
                    triangle: h.tri,
                    triangles,
                }
                .into());
            }
        }
        for (point, g) in shard.points(points).zip(&self.glossy) {
            if g.matrices.len() != glossy_len
                || g.std_error.len() != glossy_len
                || !finite(&g.matrices)
                || !finite(&g.std_error)
            {
                return Err(ShardError::BadGlossy { shard, point }.into());
            }
        }
        Ok(())
    }
}

/// Puts the per-point results of a complete set of shards back in point order. Refuses a set
/// that is not exactly shards `0..N` of one `N`.
pub(crate) fn assemble(
    shards: Vec<ShardResult>,
    points: usize,
) -> Result<(Vec<PointDirect>, Vec<PointGlossy>), BakeError> {
    let Some(count) = shards.first().map(|s| s.shard.count) else {
        return Err(ShardError::NoShards.into());
    };
    let mut seen = vec![false; count];
    for s in &shards {
        if s.shard.count != count {
            return Err(ShardError::OtherSplit {
                shard: s.shard,
                count,
            }
            .into());
        }
        if std::mem::replace(&mut seen[s.shard.index], true) {
            return Err(ShardError::Duplicate { shard: s.shard }.into());
        }
    }
    if let Some(index) = seen.iter().position(|&b| !b) {
        return Err(ShardError::Missing { index, count }.into());
    }
    let glossy = shards.iter().any(|s| !s.glossy.is_empty());
    let mut direct = vec![PointDirect::default(); points];
    let mut gl = if glossy {
        vec![PointGlossy::default(); points]
    } else {
        Vec::new()
    };
    for s in shards {
        let sh = s.shard;
        for (p, d) in sh.points(points).zip(s.direct) {
            direct[p] = d;
        }
        for (p, g) in sh.points(points).zip(s.glossy) {
            gl[p] = g;
        }
    }
    Ok((direct, gl))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every point lands in exactly one shard, and `len` counts `points`.
    #[test]
    fn shards_partition_the_points() {
        for np in [0, 1, 5, 12, 13] {
            for n in 1..6 {
                let mut owner = vec![0; np];
                for i in 0..n {
                    let s = Shard::new(i, n).unwrap();
                    assert_eq!(s.points(np).count(), s.len(np));
                    for p in s.points(np) {
                        assert!(s.contains(p));
                        owner[p] += 1;
                    }
                }
                assert!(owner.iter().all(|&c| c == 1), "np {np} n {n}");
            }
        }
        assert!(Shard::new(3, 3).is_err() && Shard::new(0, 0).is_err());
    }
}
