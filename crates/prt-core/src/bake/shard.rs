//! Sharded bakes: the per-point pass of a bake split over processes or machines, then finished
//! in one place with output bit-identical to a single-process bake.
//!
//! # What a shard is
//! Shard `I/N` owns the bake points `p` with `p % N == I` (round robin rather than contiguous
//! blocks: point order follows the asset's vertex order, which is spatially coherent, so blocks
//! would give one shard a whole cavity and another an open floor; round robin spreads the cost).
//! [`Bake::run_shard`](super::Bake::run_shard) runs, for those points only, everything that
//! depends on nothing but the point itself:
//! - phase 1, the direct transfer (unit albedo), its standard error and the point's bounce row
//!   (hits), exactly as the single-process bake computes them (the samples of a point are seeded
//!   by `(seed, point, replicate)`, never by a thread or a shard);
//! - the glossy matrices when the bake does not interreflect (shadowed glossy needs nothing but
//!   the point's own samples).
//!
//! [`Bake::finish`](super::Bake::finish) puts the [`ShardResult`]s of all `N` shards back in
//! point order, then runs phase 2 (the interreflection solve, which couples every point) and
//! phase 3 for interreflected glossy (which gathers the solved transfer at the hit points). Both
//! are deterministic and sequential in their reductions, so the result equals
//! [`Bake::run`](super::Bake::run) bit for bit; `run` is itself `run_shard(0/1)` + `finish`.
//!
//! Timings of a finished bake: `direct` (and `glossy` for the shard-side part) are the sums of
//! the shards' wall times, `total` is the shards' totals plus the finish.

use super::error::{BakeError, ShardError};
use super::gather::PackedHit;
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
    pub fn new(index: usize, count: usize) -> Result<Self, BakeError> {
        if count == 0 || index >= count {
            return Err(ShardError::BadIndex { index, count }.into());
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

/// Phase-1 result of one point.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PointDirect {
    /// Direct (shadowed, no bounce) diffuse transfer for unit albedo, `bands²` coefficients (the
    /// bake scales it by the point's albedo).
    pub transfer: Vec<f64>,
    /// Standard error of every coefficient of `transfer` over the replicates (empty when
    /// computed exactly).
    pub std_error: Vec<f64>,
    /// Per-replicate means of the unit-albedo transfer minus `transfer`, `R` blocks of
    /// `bands²`, quantised: `replicate_scale * q` (empty when computed exactly). With the
    /// replicates' bounce hits they give the noise of the interreflected transfer; a noise
    /// estimate needs no more than 16 bits of each deviation (2 bytes instead of 8 per entry,
    /// the largest per-point array of a million-point bake).
    pub replicate_deviation: Vec<i16>,
    /// The quantum of `replicate_deviation` (largest |deviation| / 32767).
    pub replicate_scale: f32,
    /// Bounce hits (the point's row of the bounce operator, `bounce.rs`): every
    /// replicate's occluded samples in turn, in sample order; each carries `1/samples` of the
    /// row (empty unless the bake interreflects).
    pub hits: Vec<PackedHit>,
    /// Where each replicate's part of `hits` starts, then `hits.len()` (empty without hits).
    pub hit_offsets: Vec<u32>,
    /// Diffuse samples taken (0 when not traced).
    pub samples: usize,
    /// Rays traced for the point.
    pub rays: u64,
    /// Thread seconds in tracer calls (report only, never in the output).
    pub tracer_seconds: f64,
    /// Thread seconds of the whole point (report only, never in the output).
    pub seconds: f64,
}

/// Glossy matrices of one point, computed shard-side (bakes that do not interreflect).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PointGlossy {
    /// The glossy transfer matrices, `[channel][row][column]` (row = incident coefficient,
    /// column = source coefficient).
    pub matrices: Vec<f64>,
    /// Standard error of every entry of `matrices` over the replicates, same layout.
    pub std_error: Vec<f64>,
    /// Rays traced for the point.
    pub rays: u64,
    /// Thread seconds in tracer calls (report only, never in the output).
    pub tracer_seconds: f64,
    /// Thread seconds of the whole point (report only, never in the output).
    pub seconds: f64,
}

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
pub(super) fn assemble(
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
