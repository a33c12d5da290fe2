//! RGB expansions (`[r, g, b]` per coefficient) as three scalar channels.
//!
//! Every `*_rgb` twin of an SH routine checks its RGB input, splits it into channels here, runs
//! the scalar routine (or its scalar kernel) on each channel and merges the results, so each
//! computation is written once. Splitting and merging only copy values: per channel a twin
//! returns exactly what the scalar routine returns for that channel.

/// The three channels of an RGB coefficient vector.
pub(crate) fn split(coeffs: &[[f64; 3]]) -> [Vec<f64>; 3] {
    std::array::from_fn(|k| coeffs.iter().map(|c| c[k]).collect())
}

/// Interleaves three channels of equal length (inverse of [`split`]).
pub(crate) fn merge(channels: &[Vec<f64>; 3]) -> Vec<[f64; 3]> {
    let [r, g, b] = channels;
    r.iter()
        .zip(g)
        .zip(b)
        .map(|((&r, &g), &b)| [r, g, b])
        .collect()
}

/// `f` applied to each channel, results interleaved: `f` maps a channel to a vector of the
/// same length for every channel.
pub(crate) fn map<E>(
    coeffs: &[[f64; 3]],
    mut f: impl FnMut(&[f64]) -> Result<Vec<f64>, E>,
) -> Result<Vec<[f64; 3]>, E> {
    let [r, g, b] = split(coeffs);
    Ok(merge(&[f(&r)?, f(&g)?, f(&b)?]))
}

/// `f` applied in place to each channel of `coeffs`.
pub(crate) fn map_in_place<E>(
    coeffs: &mut [[f64; 3]],
    mut f: impl FnMut(&mut [f64]) -> Result<(), E>,
) -> Result<(), E> {
    let mut channels = split(coeffs);
    for c in channels.iter_mut() {
        f(c)?;
    }
    coeffs.copy_from_slice(&merge(&channels));
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn split_merge_round_trip() {
        let c = vec![[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]];
        let s = split(&c);
        assert_eq!(s[1], vec![2.0, 5.0]);
        assert_eq!(merge(&s), c);
        let m = map(&c, |x| Ok::<_, ()>(x.iter().map(|v| -v).collect())).unwrap();
        assert_eq!(m[1], [-4.0, -5.0, -6.0]);
        let mut d = c.clone();
        map_in_place(&mut d, |x| {
            x.reverse();
            Ok::<_, ()>(())
        })
        .unwrap();
        assert_eq!(d, vec![[4.0, 5.0, 6.0], [1.0, 2.0, 3.0]]);
    }
}
