//! 8-bit sRGB images ([`Rgb8`]: packed RGB, row 0 on top) and the resampling of lat-long
//! radiance images for figure panels.

/// An 8-bit sRGB image, packed RGB, row 0 on top.
#[derive(Debug, Clone)]
pub struct Rgb8 {
    pub width: usize,
    pub height: usize,
    pub data: Vec<u8>,
}

impl Rgb8 {
    /// A `width x height` image filled with `colour`.
    pub fn filled(width: usize, height: usize, colour: [u8; 3]) -> Rgb8 {
        Rgb8 {
            width,
            height,
            data: colour
                .iter()
                .copied()
                .cycle()
                .take(3 * width * height)
                .collect(),
        }
    }

    /// Copies `src` (packed RGB, `w x h`) with its top-left corner at `(x0, y0)`, clipped.
    pub fn blit(&mut self, src: &[u8], w: usize, h: usize, x0: usize, y0: usize) {
        for y in 0..h.min(self.height.saturating_sub(y0)) {
            let n = w.min(self.width.saturating_sub(x0));
            let d = 3 * ((y0 + y) * self.width + x0);
            self.data[d..d + 3 * n].copy_from_slice(&src[3 * y * w..3 * (y * w + n)]);
        }
    }
}

/// Area resampling of a lat-long image to `w x h`: each output texel is the mean of the input
/// texels whose centres fall inside it (the nearest one when none does, i.e. when enlarging).
/// Plain texel means, not solid-angle weighted: rows keep constant latitude, so within an output
/// row the weights differ only across its few input rows.
pub fn resample(
    pixels: &[[f32; 3]],
    width: usize,
    height: usize,
    w: usize,
    h: usize,
) -> Vec<[f32; 3]> {
    let mut out = vec![[0.0f32; 3]; w * h];
    // Input texels i whose centres (i + 1/2)/N fall in output cell [j/n, (j+1)/n).
    let span = |j: usize, n: usize, big: usize| {
        let edge =
            |j: usize| ((j as f64 * big as f64 / n as f64 - 0.5).ceil().max(0.0) as usize).min(big);
        let (lo, hi) = (edge(j), edge(j + 1));
        if hi > lo {
            (lo, hi)
        } else {
            let c = (((j as f64 + 0.5) * big as f64 / n as f64) as usize).min(big - 1);
            (c, c + 1)
        }
    };
    for y in 0..h {
        let (y0, y1) = span(y, h, height);
        for x in 0..w {
            let (x0, x1) = span(x, w, width);
            let mut s = [0.0f64; 3];
            for yy in y0..y1 {
                for xx in x0..x1 {
                    let p = pixels[yy * width + xx];
                    (0..3).for_each(|k| s[k] += p[k] as f64);
                }
            }
            let n = ((y1 - y0) * (x1 - x0)) as f64;
            out[y * w + x] = s.map(|v| (v / n) as f32);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn resample_averages_blocks_and_keeps_means() {
        // 4x2 -> 2x1: each output texel is the mean of a 2x2 block.
        let px: Vec<[f32; 3]> = (0..8).map(|i| [i as f32, 1.0, 0.0]).collect();
        let r = resample(&px, 4, 2, 2, 1);
        assert_eq!(
            r,
            vec![
                [(0.0 + 1.0 + 4.0 + 5.0) / 4.0, 1.0, 0.0],
                [(2.0 + 3.0 + 6.0 + 7.0) / 4.0, 1.0, 0.0]
            ]
        );
        // Non-integer ratio: every input texel is used exactly once, so the sum is preserved
        // up to the weights n_out/n_in of the cells: 7x3 -> 3x2 of a constant stays constant.
        let c = vec![[2.5f32; 3]; 21];
        assert!(resample(&c, 7, 3, 3, 2).iter().all(|p| *p == [2.5; 3]));
        // Enlarging picks the nearest texel.
        let e = resample(&px, 4, 2, 8, 4);
        assert_eq!(e[0], px[0]);
        assert_eq!(e[8 * 4 - 1], px[7]);
    }
}
