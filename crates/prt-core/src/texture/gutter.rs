//! Gutter (dilation): padding each UV chart with copies of its border texels.
//!
//! A bilinear (or mip-mapped) lookup near a chart border blends the covered texels with their
//! uncovered neighbours. Left at zero (or at whatever the clear colour is), those neighbours
//! darken the chart's edges and show the seams of the UV layout. Bakers therefore extend every
//! chart by a few texels into the empty space around it: D3DX's `PRTBufferTex` texture transfer
//! and Unreal Lightmass call it the "gutter", texture tools "dilation" or "edge padding".
//!
//! [`dilate`] runs `gutter` passes. Each pass fills every still-empty texel that has at least one
//! filled 8-neighbour with the mean of those neighbours' values, reading only texels filled
//! **before** the pass: the result does not depend on the scan order (an in-place scan would smear
//! values along its direction), and a texel filled in pass `k` is exactly `k` texels (in the
//! chessboard metric) from the nearest covered texel. Covered texels never change; empty texels
//! farther than `gutter` from any covered one keep their values.
//!
//! Each pass only visits the empty neighbours of the texels filled by the previous pass (a texel
//! with a neighbour filled earlier would already have been filled), so a pass costs the size of
//! the front, not of the texture.

use super::{check_values, texel_count, TexelValue, TextureError};
use rayon::prelude::*;

/// Extends the filled texels of `mask` by `gutter` texels (see the module docs) and returns the
/// new mask (the covered texels plus the ones filled).
///
/// `values` holds `channels` values per texel, texel-major (`values[k * channels + c]`), texel
/// index `j * width + i` as everywhere in [`crate::texture`]. Arithmetic is in `f64`.
///
/// Errors: a bad size, `channels == 0`, or `mask` / `values` of the wrong length.
pub fn dilate<T: TexelValue>(
    width: u32,
    height: u32,
    mask: &[bool],
    values: &mut [T],
    channels: usize,
    gutter: u32,
) -> Result<Vec<bool>, TextureError> {
    let n = texel_count(width, height)?;
    if mask.len() != n {
        return Err(TextureError::BadLength {
            what: "gutter mask",
            expected: n,
            got: mask.len(),
        });
    }
    check_values("gutter values", n, channels, values.len())?;

    let (w, h) = (width as usize, height as usize);
    let mut filled = mask.to_vec();
    let mut front: Vec<usize> = (0..n).filter(|&k| filled[k]).collect();
    for _ in 0..gutter {
        let mut next: Vec<usize> = Vec::new();
        for &k in &front {
            for_neighbours(w, h, k, |q| {
                if !filled[q] {
                    next.push(q);
                }
            });
        }
        next.sort_unstable();
        next.dedup();
        if next.is_empty() {
            break;
        }
        // Means of the neighbours filled before this pass; written only after all are computed.
        let mut fills = vec![0.0f64; next.len() * channels];
        {
            let (filled, values) = (&filled, &*values);
            fills
                .par_chunks_mut(channels)
                .zip(next.par_iter())
                .for_each_init(
                    || vec![0.0f64; channels],
                    |acc, (out, &k)| {
                        acc.iter_mut().for_each(|a| *a = 0.0);
                        let mut count = 0usize;
                        for_neighbours(w, h, k, |q| {
                            if filled[q] {
                                count += 1;
                                for (a, v) in acc.iter_mut().zip(&values[q * channels..]) {
                                    *a += v.to_f64();
                                }
                            }
                        });
                        // count ≥ 1: k is a neighbour of a filled texel.
                        let inv = 1.0 / count as f64;
                        for (o, a) in out.iter_mut().zip(acc.iter()) {
                            *o = a * inv;
                        }
                    },
                );
        }
        for (&k, fill) in next.iter().zip(fills.chunks_exact(channels)) {
            for (v, &f) in values[k * channels..(k + 1) * channels]
                .iter_mut()
                .zip(fill)
            {
                *v = T::from_f64(f);
            }
            filled[k] = true;
        }
        front = next;
    }
    Ok(filled)
}

/// Calls `f` with the index of each in-bounds 8-neighbour of texel `k` of a `w × h` texture.
fn for_neighbours(w: usize, h: usize, k: usize, mut f: impl FnMut(usize)) {
    let (i, j) = (k % w, k / w);
    for nj in j.saturating_sub(1)..=(j + 1).min(h - 1) {
        for ni in i.saturating_sub(1)..=(i + 1).min(w - 1) {
            if ni != i || nj != j {
                f(nj * w + ni);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn single_texel_grows_into_the_5x5_block() {
        // Texel (3, 3) of an 8x8; gutter 2 fills exactly the 5x5 block |i-3|, |j-3| ≤ 2 (the
        // chessboard ball of radius 2), every filled value the covered one.
        let (w, h) = (8u32, 8u32);
        let mut mask = vec![false; 64];
        mask[3 * 8 + 3] = true;
        let mut values = vec![0.0f32; 64 * 2];
        values[(3 * 8 + 3) * 2] = 1.0;
        values[(3 * 8 + 3) * 2 + 1] = -2.5;
        let out = dilate(w, h, &mask, &mut values, 2, 2).unwrap();
        for j in 0..8usize {
            for i in 0..8usize {
                let k = j * 8 + i;
                let inside = i.abs_diff(3) <= 2 && j.abs_diff(3) <= 2;
                assert_eq!(out[k], inside, "({i}, {j})");
                let want = if inside { [1.0, -2.5] } else { [0.0, 0.0] };
                assert_eq!(values[k * 2..k * 2 + 2], want, "({i}, {j})");
            }
        }
        // On a 5x5 with the texel in the middle, gutter 2 fills everything.
        let mut mask = vec![false; 25];
        mask[12] = true;
        let mut values = vec![0.0f64; 25];
        values[12] = 1.0;
        let out = dilate(5, 5, &mask, &mut values, 1, 2).unwrap();
        assert!(out.iter().all(|&m| m));
        assert!(values.iter().all(|&v| v == 1.0));
    }

    #[test]
    fn gutter_zero_changes_nothing() {
        let mask = vec![true, false, false, true];
        let mut values = vec![1.0f32, 7.0, 8.0, 3.0];
        let out = dilate(2, 2, &mask, &mut values, 1, 0).unwrap();
        assert_eq!(out, mask);
        assert_eq!(values, [1.0, 7.0, 8.0, 3.0]);
    }

    #[test]
    fn each_pass_reads_only_the_previous_one() {
        // A 5x1 strip with 1 at the left end and 3 at the right. Pass 1 fills (1) with 1 and (3)
        // with 3; pass 2 fills (2) with their mean 2. An in-place left-to-right scan would give
        // (2) = 1 and (3) = 2 instead.
        let mask = vec![true, false, false, false, true];
        let mut values = vec![1.0f64, 0.0, 0.0, 0.0, 3.0];
        let out = dilate(5, 1, &mask, &mut values, 1, 1).unwrap();
        assert_eq!(out, [true, true, false, true, true]);
        assert_eq!(values, [1.0, 1.0, 0.0, 3.0, 3.0]);
        let mut values = vec![1.0f64, 0.0, 0.0, 0.0, 3.0];
        let out = dilate(5, 1, &mask, &mut values, 1, 5).unwrap();
        assert!(out.iter().all(|&m| m));
        assert_eq!(values, [1.0, 1.0, 2.0, 3.0, 3.0]);
        // Diagonal neighbours count: in a 3x3 with covered corners (0,0) = 4 and (2,2) = 8, the
        // centre sees both and takes 6; (1,0) sees only (0,0).
        let mut mask = vec![false; 9];
        mask[0] = true;
        mask[8] = true;
        let mut values = vec![0.0f32; 9];
        values[0] = 4.0;
        values[8] = 8.0;
        dilate(3, 3, &mask, &mut values, 1, 1).unwrap();
        assert_eq!(values, [4.0, 4.0, 0.0, 4.0, 6.0, 8.0, 0.0, 8.0, 8.0]);
    }

    #[test]
    fn empty_mask_stays_empty_and_bad_lengths_are_refused() {
        let mut values = vec![5.0f32; 6];
        let out = dilate(3, 2, &[false; 6], &mut values, 1, 3).unwrap();
        assert_eq!(out, [false; 6]);
        assert_eq!(values, [5.0; 6]);
        assert_eq!(
            dilate(3, 2, &[false; 5], &mut values, 1, 1),
            Err(TextureError::BadLength {
                what: "gutter mask",
                expected: 6,
                got: 5
            })
        );
        assert_eq!(
            dilate(3, 2, &[false; 6], &mut values, 2, 1),
            Err(TextureError::BadLength {
                what: "gutter values",
                expected: 12,
                got: 6
            })
        );
        assert_eq!(
            dilate(3, 2, &[false; 6], &mut values, 0, 1),
            Err(TextureError::ZeroChannels("gutter values"))
        );
        assert!(matches!(
            dilate(0, 2, &[], &mut values, 1, 1),
            Err(TextureError::EmptySize { .. })
        ));
    }
}
