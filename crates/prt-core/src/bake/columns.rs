//! Vectors of `nc` interleaved columns (`v[row * nc + k]`), as the solver keeps its right-hand
//! sides and Krylov vectors: per-column norms, dot products and scaled sums, in parallel over
//! fixed parts of [`REDUCE_ROWS`] rows whose sums are added in part order (the same bits for any
//! thread count), and [`LineAligned`] storage.

use rayon::prelude::*;

/// Rows per part of a reduction.
pub(crate) const REDUCE_ROWS: usize = 4096;

/// The per-column sums of the parts, added in part order.
fn sum_parts(parts: impl IntoIterator<Item = Vec<f64>>, nc: usize) -> Vec<f64> {
    let mut acc = vec![0.0; nc];
    for p in parts {
        for (a, x) in acc.iter_mut().zip(p) {
            *a += x;
        }
    }
    acc
}

/// Per-column norms of `v`: 2-norm and max-norm.
pub(crate) fn column_norms(v: &[f64], nc: usize) -> (Vec<f64>, Vec<f64>) {
    let parts: Vec<(Vec<f64>, Vec<f64>)> = v
        .par_chunks(REDUCE_ROWS * nc)
        .map(|rows| {
            let (mut two, mut inf) = (vec![0.0; nc], vec![0.0f64; nc]);
            for row in rows.chunks_exact(nc) {
                for k in 0..nc {
                    two[k] += row[k] * row[k];
                    inf[k] = inf[k].max(row[k].abs());
                }
            }
            (two, inf)
        })
        .collect();
    let mut inf = vec![0.0f64; nc];
    for (_, m) in &parts {
        for (a, x) in inf.iter_mut().zip(m) {
            *a = a.max(*x);
        }
    }
    let two = sum_parts(parts.into_iter().map(|(s, _)| s), nc);
    (two.into_iter().map(f64::sqrt).collect(), inf)
}

/// Per-column dot products of `a` and `c`.
pub(crate) fn column_dots(a: &[f64], c: &[f32], nc: usize) -> Vec<f64> {
    let parts: Vec<Vec<f64>> = a
        .par_chunks(REDUCE_ROWS * nc)
        .zip(c.par_chunks(REDUCE_ROWS * nc))
        .map(|(ra, rc)| {
            let mut d = vec![0.0; nc];
            for (ra, rc) in ra.chunks_exact(nc).zip(rc.chunks_exact(nc)) {
                for k in 0..nc {
                    d[k] += ra[k] * rc[k] as f64;
                }
            }
            d
        })
        .collect();
    sum_parts(parts, nc)
}

/// `a[row][k] += f[k] * c[row][k]` (in parallel: each entry is its own sum).
pub(crate) fn add_scaled_columns(a: &mut [f64], f: &[f64], c: &[f32], nc: usize) {
    a.par_chunks_mut(REDUCE_ROWS * nc)
        .zip(c.par_chunks(REDUCE_ROWS * nc))
        .for_each(|(ra, rc)| {
            for (ra, rc) in ra.chunks_exact_mut(nc).zip(rc.chunks_exact(nc)) {
                for k in 0..nc {
                    ra[k] += f[k] * rc[k] as f64;
                }
            }
        });
}

/// A vector whose data starts on a 64-byte cache line. A product reads one row of `x` per bounce
/// entry, at random; a row of 16 f32 then spans one line instead of two (an allocation's
/// start is only 16-byte aligned).
pub(crate) struct LineAligned<T> {
    buf: Vec<T>,
    start: usize,
    len: usize,
}

impl<T: Copy + Default> LineAligned<T> {
    pub fn zeroed(len: usize) -> Self {
        let size = std::mem::size_of::<T>();
        let buf = vec![T::default(); len + 64 / size];
        let start = (64 - buf.as_ptr() as usize % 64) % 64 / size;
        LineAligned { buf, start, len }
    }
}

impl<T> std::ops::Deref for LineAligned<T> {
    type Target = [T];
    fn deref(&self) -> &[T] {
        &self.buf[self.start..self.start + self.len]
    }
}

impl<T> std::ops::DerefMut for LineAligned<T> {
    fn deref_mut(&mut self) -> &mut [T] {
        &mut self.buf[self.start..self.start + self.len]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn column_sums_match_a_sequential_sum_and_do_not_depend_on_threads() {
        // 3 columns over 10_000 rows (three parts): values k/7 - row/1000, so the sums are not
        // exact in f64 and the part order matters; 1 and 2 threads give the same bits, and the
        // sums agree with a plain sequential sum to rounding: both sum 10^4 non-negative terms,
        // each within n ε = 1.1e-12 relative of the exact sum, so within 2.2e-12 of each other.
        let (nc, rows) = (3, 10_000);
        let v: Vec<f64> = (0..rows * nc)
            .map(|i| (i % nc) as f64 / 7.0 - (i / nc) as f64 / 1000.0)
            .collect();
        let c: Vec<f32> = v.iter().map(|&x| x as f32).collect();
        let run = |threads| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| (column_norms(&v, nc), column_dots(&v, &c, nc)))
        };
        let (a, b) = (run(1), run(2));
        let bits = |x: &[f64]| x.iter().map(|y| y.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&a.0 .0), bits(&b.0 .0));
        assert_eq!(bits(&a.1), bits(&b.1));
        for k in 0..nc {
            let col = v.iter().skip(k).step_by(nc);
            let two = col.clone().map(|x| x * x).sum::<f64>().sqrt();
            let inf = col.clone().fold(0.0f64, |m, x| m.max(x.abs()));
            let dot: f64 = v
                .iter()
                .zip(&c)
                .skip(k)
                .step_by(nc)
                .map(|(x, y)| x * *y as f64)
                .sum();
            assert!((a.0 .0[k] - two).abs() <= 2.2e-12 * two, "{k}");
            assert_eq!(a.0 .1[k], inf);
            assert!((a.1[k] - dot).abs() <= 2.2e-12 * dot, "{k}");
        }
    }

    #[test]
    fn line_aligned_starts_on_a_cache_line() {
        for len in [1, 15, 16, 1000] {
            let v = LineAligned::<f32>::zeroed(len);
            assert_eq!(v.as_ptr() as usize % 64, 0);
            assert_eq!(v.len(), len);
            let w = LineAligned::<f64>::zeroed(len);
            assert_eq!(w.as_ptr() as usize % 64, 0);
        }
    }
}
