//! What a ray that hits the mesh brings back: the hit's barycentric weights on the hit triangle's
//! bake points, summed into a point's *bounce row* (the row of the hit matrix `H` of
//! [`super::solver`]), or used to interpolate the solved transfer at the hit (interreflected
//! glossy).

use super::gather_mesh::GatherMesh;

/// Barycentric weights `(1-u-v, u, v)`, clamped to `[0, 1]` and renormalised so that each hit
/// transports exactly its sample's weight (keeps the rows non-expansive).
#[inline]
pub(crate) fn bary(u: f32, v: f32) -> [f64; 3] {
    let (u, v) = (u as f64, v as f64);
    let w = [
        (1.0 - u - v).clamp(0.0, 1.0),
        u.clamp(0.0, 1.0),
        v.clamp(0.0, 1.0),
    ];
    let s = w[0] + w[1] + w[2];
    if s > 0.0 {
        w.map(|x| x / s)
    } else {
        [1.0 / 3.0; 3]
    }
}

/// Bounce row of a point from its hits `(triangle, u, v)`, one list per replicate: each hit
/// spreads `1/total` over the points it interpolates on the gather mesh `g` (the hit triangle's
/// corners, or a refined leaf's). Each replicate's part is summed in the dense `scratch` (all
/// zeros on entry and on return) in sample order, then emitted sorted by point: linear in the
/// hits, no sort of the hits themselves. Returns the row and where each replicate's part starts
/// (then the row's length); both empty without hits.
pub(crate) fn bounce_row(
    hits: &[Vec<(u32, f32, f32)>],
    g: &GatherMesh,
    corner_points: &[[u32; 3]],
    total: f64,
    scratch: &mut [f64],
) -> (Vec<(u32, f64)>, Vec<u32>) {
    if hits.iter().all(|h| h.is_empty()) {
        return (Vec::new(), Vec::new());
    }
    let mut row = Vec::new();
    let mut offsets = Vec::with_capacity(hits.len() + 1);
    let mut touched: Vec<u32> = Vec::new();
    for rep in hits {
        offsets.push(row.len() as u32);
        for &(tri, u, v) in rep {
            let (cp, w) = g.locate(corner_points, tri, u, v);
            for (q, w) in cp.iter().zip(w) {
                if w > 0.0 {
                    let s = &mut scratch[*q as usize];
                    if *s == 0.0 {
                        touched.push(*q);
                    }
                    *s += w / total;
                }
            }
        }
        touched.sort_unstable();
        row.extend(touched.drain(..).map(|q| {
            let w = std::mem::take(&mut scratch[q as usize]);
            (q, w)
        }));
    }
    offsets.push(row.len() as u32);
    (row, offsets)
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
