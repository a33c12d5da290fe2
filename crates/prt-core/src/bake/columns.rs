//! Vectors of `nc` interleaved columns (`v[row * nc + k]`), as the solver keeps its right-hand
//! sides and Krylov vectors: per-column norms, dot products and scaled sums, in parallel over
//! fixed parts of [`REDUCE_ROWS`] rows whose sums are added in part order (the same bits for any
//! thread count).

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

/// Per-column dot products of `a` with each of `cs` (`[i][k]`) in one pass over `a`: the
/// projections of classical Gram-Schmidt, which read the (f64, larger than any cache) work
/// vector once instead of once per basis vector.
pub(crate) fn column_dots_many(a: &[f64], cs: &[&[f32]], nc: usize) -> Vec<Vec<f64>> {
    let part = REDUCE_ROWS * nc;
    let parts: Vec<Vec<f64>> = a
        .par_chunks(part)
        .enumerate()
        .map(|(n, ra)| {
            // [i * nc + k]: column k of the dot with cs[i].
            let mut d = vec![0.0; cs.len() * nc];
            for (c, di) in cs.iter().zip(d.chunks_exact_mut(nc)) {
                let rc = &c[n * part..n * part + ra.len()];
                for (ra, rc) in ra.chunks_exact(nc).zip(rc.chunks_exact(nc)) {
                    for k in 0..nc {
                        di[k] += ra[k] * rc[k] as f64;
                    }
                }
            }
            d
        })
        .collect();
    sum_parts(parts, cs.len() * nc)
        .chunks_exact(nc)
        .map(<[f64]>::to_vec)
        .collect()
}

/// `a[row][k] += Σ_i f[i][k] * cs[i][row][k]` in one pass over `a` (classical Gram-Schmidt's
/// subtractions, with `f` the negated projections, and the solution's update), in basis order
/// per entry, returning the 2-norms of the result's columns. With `copy = Some((out, c))` the
/// same pass also writes `out[row][k] = a[row][k] * c[k]` rounded to f32 (the next Krylov
/// vector: one pass over `a` instead of two).
pub(crate) fn add_columns_many(
    a: &mut [f64],
    f: &[Vec<f64>],
    cs: &[&[f32]],
    nc: usize,
    copy: Option<(&mut [f32], &[f64])>,
) -> Vec<f64> {
    let part = REDUCE_ROWS * nc;
    // Part `n` of `a` (and of `out`); returns its column sums of squares.
    let add_part = |n: usize, ra: &mut [f64], out: Option<(&mut [f32], &[f64])>| {
        for (fi, c) in f.iter().zip(cs) {
            let rc = &c[n * part..n * part + ra.len()];
            for (ra, rc) in ra.chunks_exact_mut(nc).zip(rc.chunks_exact(nc)) {
                for k in 0..nc {
                    ra[k] += fi[k] * rc[k] as f64;
                }
            }
        }
        let mut two = vec![0.0; nc];
        for ra in ra.chunks_exact(nc) {
            for k in 0..nc {
                two[k] += ra[k] * ra[k];
            }
        }
        if let Some((ro, c)) = out {
            for (o, r) in ro.chunks_exact_mut(nc).zip(ra.chunks_exact(nc)) {
                for k in 0..nc {
                    o[k] = (r[k] * c[k]) as f32;
                }
            }
        }
        two
    };
    let parts: Vec<Vec<f64>> = match copy {
        None => a
            .par_chunks_mut(part)
            .enumerate()
            .map(|(n, ra)| add_part(n, ra, None))
            .collect(),
        Some((out, c)) => a
            .par_chunks_mut(part)
            .zip(out.par_chunks_mut(part))
            .enumerate()
            .map(|(n, (ra, ro))| add_part(n, ra, Some((ro, c))))
            .collect(),
    };
    sum_parts(parts, nc).into_iter().map(f64::sqrt).collect()
}

/// `out[row][k] = a[row][k] * scale[k]` rounded to f32.
pub(crate) fn scaled_to_f32(a: &[f64], nc: usize, scale: &[f64], out: &mut [f32]) {
    let part = REDUCE_ROWS * nc;
    out.par_chunks_mut(part)
        .zip(a.par_chunks(part))
        .for_each(|(ro, ra)| {
            for (o, r) in ro.chunks_exact_mut(nc).zip(ra.chunks_exact(nc)) {
                for k in 0..nc {
                    o[k] = (r[k] * scale[k]) as f32;
                }
            }
        });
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
                .install(|| (column_norms(&v, nc), column_dots_many(&v, &[&c, &c], nc)))
        };
        let (a, b) = (run(1), run(2));
        let bits = |x: &[f64]| x.iter().map(|y| y.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&a.0 .0), bits(&b.0 .0));
        assert_eq!(bits(&a.1[0]), bits(&b.1[0]));
        assert_eq!(bits(&a.1[0]), bits(&a.1[1]));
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
            assert!((a.1[0][k] - dot).abs() <= 2.2e-12 * dot, "{k}");
        }
    }

    #[test]
    fn adding_many_columns_is_the_sequential_sum_and_its_norm() {
        // Each entry is computed alone, in basis order: the same bits as a plain loop (and so
        // for any thread count); the returned norms are part sums as above, within 2.2e-12.
        let (nc, rows) = (2, 9_000);
        let a: Vec<f64> = (0..rows * nc).map(|i| (i as f64 * 0.37).sin()).collect();
        let cs: Vec<Vec<f32>> = (1..4)
            .map(|j| {
                (0..rows * nc)
                    .map(|i| ((i * j) as f32 * 0.11).cos())
                    .collect()
            })
            .collect();
        let views: Vec<&[f32]> = cs.iter().map(|c| &c[..]).collect();
        let f = vec![vec![0.3, -0.2], vec![1.0 / 3.0, 0.7], vec![-0.05, 2.0]];
        let mut want = a.clone();
        for (i, w) in want.iter_mut().enumerate() {
            for (fi, c) in f.iter().zip(&cs) {
                *w += fi[i % nc] * c[i] as f64;
            }
        }
        for threads in [1, 2] {
            let mut got = a.clone();
            let norms = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| add_columns_many(&mut got, &f, &views, nc, None));
            assert_eq!(got, want);
            // The copy is the result times c, rounded to f32, and leaves the rest unchanged.
            let (mut again, mut out) = (a.clone(), vec![0f32; rows * nc]);
            let c = [0.25, 3.0];
            let copied = add_columns_many(&mut again, &f, &views, nc, Some((&mut out, &c)));
            assert_eq!((&again, &copied), (&got, &norms));
            for (i, o) in out.iter().enumerate() {
                assert_eq!(*o, (want[i] * c[i % nc]) as f32);
            }
            for (k, n) in norms.iter().enumerate() {
                let two = want
                    .iter()
                    .skip(k)
                    .step_by(nc)
                    .map(|x| x * x)
                    .sum::<f64>()
                    .sqrt();
                assert!((n - two).abs() <= 2.2e-12 * two, "{k}");
            }
        }
    }
}
