//! Barycentric weights of a hit: how one sample spreads over its triangle's three points.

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
