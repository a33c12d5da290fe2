//! What a ray that hits the mesh brings back: the hit ([`PackedHit`]), whose barycentric weights
//! on the hit triangle's points (or a refined leaf's) make one sample of a point's *bounce row*
//! (the row of the bounce operator `H` of [`crate::bake::solve`], see `bounce/hits.rs`), or
//! interpolate the solved transfer at the hit (interreflected glossy).

use crate::bake::gather::mesh::GatherMesh;

/// One bounce hit as the bake keeps it until the solve: the hit triangle and its barycentric
/// `(u, v)` quantised to 16 bits each (8 bytes; the weights it spreads, `bary` of the
/// dequantised `(u, v)`, are off by at most `2^-17`, far below the bake's noise, and still sum to
/// exactly 1). Kept raw rather than spread over the points it interpolates: a hit is 8 bytes, its
/// three `(point, weight)` entries would be 24 (or 48 in f64), and on a dense mesh hits seldom
/// share a point to merge. The solve interpolates at the hits on the fly, or locates them once
/// for its own duration where memory allows (`bounce/hits.rs`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct PackedHit {
    pub tri: u32,
    /// `u` in the low 16 bits, `v` in the high 16 bits, each `round(x * 65535)`.
    pub uv: u32,
}

impl PackedHit {
    /// Packs a hit at `(u, v)` on triangle `tri` (`u, v` clamped to `[0, 1]`).
    #[inline]
    pub fn new(tri: u32, u: f32, v: f32) -> Self {
        let q = |x: f32| (x.clamp(0.0, 1.0) * 65535.0).round() as u32;
        PackedHit {
            tri,
            uv: q(u) | (q(v) << 16),
        }
    }

    /// The dequantised `(u, v)`.
    #[inline]
    pub fn uv(self) -> (f32, f32) {
        const S: f32 = 1.0 / 65535.0;
        ((self.uv & 0xffff) as f32 * S, (self.uv >> 16) as f32 * S)
    }

    /// The points the hit interpolates on the gather mesh `g`, and their weights.
    #[inline]
    pub(crate) fn locate(self, g: &GatherMesh, corner_points: &[[u32; 3]]) -> ([u32; 3], [f64; 3]) {
        let (u, v) = self.uv();
        g.locate(corner_points, self.tri, u, v)
    }
}

/// The bounce hits of a point from its sampler's hits `(triangle, u, v)`, one list per replicate:
/// all replicates in turn, in sample order, and where each replicate's part starts (then the
/// total). Both empty without hits.
pub(crate) fn pack_hits(hits: &[Vec<(u32, f32, f32)>]) -> (Vec<PackedHit>, Vec<u32>) {
    if hits.iter().all(|h| h.is_empty()) {
        return (Vec::new(), Vec::new());
    }
    let mut out = Vec::with_capacity(hits.iter().map(Vec::len).sum());
    let mut offsets = Vec::with_capacity(hits.len() + 1);
    for rep in hits {
        offsets.push(out.len() as u32);
        out.extend(rep.iter().map(|&(t, u, v)| PackedHit::new(t, u, v)));
    }
    offsets.push(out.len() as u32);
    (out, offsets)
}

/// Transfer of channel `c` interpolated at a hit: `out = Σ_k w_k T(corners_k, c)` over the hit
/// triangle's points with barycentric weights `w`. `transfer` is `[point][channel][coefficient]`
/// with `channels` channels (`c` beyond them reads the last); `out` has the coefficient count.
#[inline]
pub(crate) fn interpolate_transfer(
    transfer: &[f64],
    channels: usize,
    corners: &[u32; 3],
    w: [f64; 3],
    c: usize,
    out: &mut [f64],
) {
    let nc = out.len();
    out.fill(0.0);
    for (q, wq) in corners.iter().zip(w) {
        let o = (*q as usize * channels + c.min(channels - 1)) * nc;
        for (x, tv) in out.iter_mut().zip(&transfer[o..o + nc]) {
            *x += wq * tv;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bake::gather::bary::bary;

    #[test]
    fn packed_hits_round_trip_within_half_a_quantum() {
        for &(u, v) in &[
            (0.0f32, 0.0f32),
            (1.0, 0.0),
            (0.0, 1.0),
            (0.25, 0.5),
            (0.3333, 0.6666),
        ] {
            let h = PackedHit::new(7, u, v);
            let (pu, pv) = h.uv();
            assert_eq!(h.tri, 7);
            // Half a quantum of 1/65535, plus f32 rounding.
            assert!((pu - u).abs() <= 0.5 / 65535.0 + 1e-7, "{u} {pu}");
            assert!((pv - v).abs() <= 0.5 / 65535.0 + 1e-7, "{v} {pv}");
            let w = bary(pu, pv);
            assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-15);
        }
        // Out-of-range barycentrics (hits on an edge, rounding) clamp into the triangle.
        assert_eq!(PackedHit::new(0, -0.1, 1.2).uv(), (0.0, 1.0));
        let (hits, offsets) = pack_hits(&[
            vec![(1, 0.5, 0.5)],
            vec![],
            vec![(2, 0.0, 0.0), (3, 1.0, 0.0)],
        ]);
        assert_eq!(offsets, vec![0, 1, 1, 3]);
        assert_eq!(
            hits.iter().map(|h| h.tri).collect::<Vec<_>>(),
            vec![1, 2, 3]
        );
        assert_eq!(pack_hits(&[vec![], vec![]]), (vec![], vec![]));
    }
}
