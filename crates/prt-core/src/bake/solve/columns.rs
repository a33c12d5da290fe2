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

/// Part `n` (of [`REDUCE_ROWS`] rows) of `a += Σ_i f[i] cs[i]` in place, in basis order per
/// entry.
fn add_part(n: usize, ra: &mut [f64], f: &[Vec<f64>], cs: &[&[f32]], nc: usize) {
    let part = REDUCE_ROWS * nc;
    for (fi, c) in f.iter().zip(cs) {
        let rc = &c[n * part..n * part + ra.len()];
        for (ra, rc) in ra.chunks_exact_mut(nc).zip(rc.chunks_exact(nc)) {
            for k in 0..nc {
                ra[k] += fi[k] * rc[k] as f64;
            }
        }
    }
}

/// `a[row][k] += Σ_i f[i][k] * cs[i][row][k]` in one pass over `a` (the solution's update), in
/// basis order per entry.
pub(crate) fn add_columns_many(a: &mut [f64], f: &[Vec<f64>], cs: &[&[f32]], nc: usize) {
    a.par_chunks_mut(REDUCE_ROWS * nc)
        .enumerate()
        .for_each(|(n, ra)| add_part(n, ra, f, cs, nc));
}

/// The 2-norms of the columns of `a + Σ_i f[i] cs[i]` (the sums of [`add_columns_many`],
/// classical Gram-Schmidt's subtractions with `f` the negated projections) without writing
/// `a`: a row at a time, its sums in registers (for the solve's widths 16 and 9), so the pass
/// reads the (f64, larger than any cache) work vector but never writes it back. With
/// `copy = Some((out, c))` it also writes `out[row][k] = (a + Σ ...)[row][k] * c[k]` rounded
/// to f32 (the next Krylov vector, the only use of the result). At 416k points the 11 passes
/// of a solve took 0.37-0.40 s in place, basis vector by basis vector over a part in the
/// second-level cache, and take 0.15 s a row at a time (timed apart from first touching the
/// new vector's pages).
pub(crate) fn remainder_norms(
    a: &[f64],
    f: &[Vec<f64>],
    cs: &[&[f32]],
    nc: usize,
    copy: Option<(&mut [f32], &[f64])>,
) -> Vec<f64> {
    match nc {
        16 => remainder_fixed::<16>(a, f, cs, copy),
        9 => remainder_fixed::<9>(a, f, cs, copy),
        // Other widths (bands 1, 2, 6...): the in-place sums on a copy of each part, which
        // stays in cache.
        _ => per_part(a, nc, copy, |scratch, n, ra, out| {
            scratch.clear();
            scratch.extend_from_slice(ra);
            add_part(n, scratch, f, cs, nc);
            let mut two = vec![0.0; nc];
            for r in scratch.chunks_exact(nc) {
                for k in 0..nc {
                    two[k] += r[k] * r[k];
                }
            }
            if let Some((o, c)) = out {
                for (o, r) in o.chunks_exact_mut(nc).zip(scratch.chunks_exact(nc)) {
                    for k in 0..nc {
                        o[k] = (r[k] * c[k]) as f32;
                    }
                }
            }
            two
        }),
    }
}

/// [`remainder_norms`] for `N` columns: a row at a time, its sums in registers.
fn remainder_fixed<const N: usize>(
    a: &[f64],
    f: &[Vec<f64>],
    cs: &[&[f32]],
    copy: Option<(&mut [f32], &[f64])>,
) -> Vec<f64> {
    let part = REDUCE_ROWS * N;
    let fs: Vec<[f64; N]> = f.iter().map(|fi| fi[..N].try_into().unwrap()).collect();
    per_part(a, N, copy, |_, n, ra, mut out| {
        let mut two = [0.0; N];
        for (row, ar) in ra.chunks_exact(N).enumerate() {
            let at = n * part + row * N;
            let mut r: [f64; N] = ar.try_into().unwrap();
            for (fi, c) in fs.iter().zip(cs) {
                let cr: &[f32; N] = c[at..at + N].try_into().unwrap();
                for k in 0..N {
                    r[k] += fi[k] * cr[k] as f64;
                }
            }
            for k in 0..N {
                two[k] += r[k] * r[k];
            }
            if let Some((o, c)) = out.as_mut() {
                let o: &mut [f32; N] = (&mut o[row * N..(row + 1) * N]).try_into().unwrap();
                for k in 0..N {
                    o[k] = (r[k] * c[k]) as f32;
                }
            }
        }
        two.to_vec()
    })
}

/// The 2-norms from `body(scratch, n, part n of a, part n of out and c)`, which returns the
/// part's column sums of squares, run over the parts in parallel and added in part order.
fn per_part<B>(a: &[f64], nc: usize, copy: Option<(&mut [f32], &[f64])>, body: B) -> Vec<f64>
where
    B: Fn(&mut Vec<f64>, usize, &[f64], Option<(&mut [f32], &[f64])>) -> Vec<f64> + Sync,
{
    let part = REDUCE_ROWS * nc;
    let parts: Vec<Vec<f64>> = match copy {
        None => a
            .par_chunks(part)
            .enumerate()
            .map_init(Vec::new, |scratch, (n, ra)| body(scratch, n, ra, None))
            .collect(),
        Some((out, c)) => a
            .par_chunks(part)
            .zip(out.par_chunks_mut(part))
            .enumerate()
            .map_init(Vec::new, |scratch, (n, (ra, ro))| {
                body(scratch, n, ra, Some((ro, c)))
            })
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
        // for any thread count); the remainder's norms are part sums as above, within 2.2e-12
        // of a sequential sum.
        // Widths 16 and 9 run the row-at-a-time remainder, 2 the one on a copy of each part.
        for nc in [2, 9, 16] {
            let rows = 9_000;
            let a: Vec<f64> = (0..rows * nc).map(|i| (i as f64 * 0.37).sin()).collect();
            let cs: Vec<Vec<f32>> = (1..4)
                .map(|j| {
                    (0..rows * nc)
                        .map(|i| ((i * j) as f32 * 0.11).cos())
                        .collect()
                })
                .collect();
            let views: Vec<&[f32]> = cs.iter().map(|c| &c[..]).collect();
            let f: Vec<Vec<f64>> = [0.3, 1.0 / 3.0, -0.05]
                .iter()
                .map(|&g| (0..nc).map(|k| g * (1.0 + k as f64 * 0.7)).collect())
                .collect();
            let mut want = a.clone();
            for (i, w) in want.iter_mut().enumerate() {
                for (fi, c) in f.iter().zip(&cs) {
                    *w += fi[i % nc] * c[i] as f64;
                }
            }
            let c: Vec<f64> = (0..nc).map(|k| 0.25 * (k + 1) as f64).collect();
            for threads in [1, 2] {
                let pool = rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .unwrap();
                let mut got = a.clone();
                pool.install(|| add_columns_many(&mut got, &f, &views, nc));
                assert_eq!(got, want);
                // The remainder's norms are the result's sums of squares over parts of
                // REDUCE_ROWS rows, each in row order, the parts added in order (exactly), its
                // copy the result times c rounded to f32, and `a` is only read.
                let mut acc = vec![0.0; nc];
                for part in want.chunks(REDUCE_ROWS * nc) {
                    let mut two = vec![0.0; nc];
                    for r in part.chunks_exact(nc) {
                        for k in 0..nc {
                            two[k] += r[k] * r[k];
                        }
                    }
                    for k in 0..nc {
                        acc[k] += two[k];
                    }
                }
                let norms: Vec<f64> = acc.into_iter().map(f64::sqrt).collect();
                let mut out = vec![0f32; rows * nc];
                let copied =
                    pool.install(|| remainder_norms(&a, &f, &views, nc, Some((&mut out, &c))));
                assert_eq!(copied, norms, "{nc}");
                assert_eq!(remainder_norms(&a, &f, &views, nc, None), norms, "{nc}");
                for (i, o) in out.iter().enumerate() {
                    assert_eq!(*o, (want[i] * c[i % nc]) as f32);
                }
                for (k, n) in copied.iter().enumerate() {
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
}
