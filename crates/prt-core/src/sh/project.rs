//! Projection of weighted samples onto SH: `c_lm = Σ_k w_k f_k y_lm(d_k)`, and the chunked,
//! deterministic accumulation that the brute-force image projections
//! ([`crate::envmap::project_cube`]) share.
//!
//! # Precision and determinism
//!
//! Everything accumulates in f64. Points are summed in blocks of 256 before being added to the
//! running total, which keeps the rounding of long sums near `ε √(count)`. Work is split into
//! chunks that depend only on the input sizes, never on the thread count, and chunk sums are
//! combined in chunk order: results are bit-identical for any rayon pool.
//!
//! # Errors
//!
//! `bands == 0`, buffer lengths that do not match, zero or non-finite directions and non-finite
//! weights or values ([`ShError::NonFinite`] names the sample) are errors; nothing here panics
//! on bad input.

use super::{eval::normalize, Evaluator64, ShError};
use rayon::prelude::*;

pub(crate) fn check_bands(bands: usize) -> Result<(), ShError> {
    if bands == 0 {
        Err(ShError::BadBands(0))
    } else {
        Ok(())
    }
}

pub(crate) fn check_len(what: &'static str, expected: usize, got: usize) -> Result<(), ShError> {
    if expected != got {
        Err(ShError::BadLength {
            what,
            expected,
            got,
        })
    } else {
        Ok(())
    }
}

/// Running sums `Σ w v_ch y_q` of a brute-force projection, channel-major so the inner loop is
/// a contiguous multiply-add over the basis. Points are summed in blocks of 256 before being
/// added to the total, which keeps the rounding of long sums near `ε √(count)`.
pub(crate) struct Accumulator<'a, const C: usize> {
    ev: &'a Evaluator64,
    nc: usize,
    y: Vec<f64>,
    block: Vec<f64>,
    total: Vec<f64>,
    pending: usize,
}

impl<'a, const C: usize> Accumulator<'a, C> {
    fn new(ev: &'a Evaluator64) -> Self {
        let nc = ev.len();
        Accumulator {
            ev,
            nc,
            y: vec![0.0; nc],
            block: vec![0.0; C * nc],
            total: vec![0.0; C * nc],
            pending: 0,
        }
    }

    /// Adds the point: `d` unit, weight `w`, value `v`.
    #[inline]
    pub(crate) fn add(&mut self, d: [f64; 3], w: f64, v: [f64; C]) {
        self.ev.eval_unit_unchecked(d, &mut self.y);
        for (ch, b) in self.block.chunks_exact_mut(self.nc).enumerate() {
            let s = w * v[ch];
            for (b, y) in b.iter_mut().zip(&self.y) {
                *b += y * s;
            }
        }
        self.pending += 1;
        if self.pending == 256 {
            self.flush();
        }
    }

    fn flush(&mut self) {
        for (t, b) in self.total.iter_mut().zip(self.block.iter_mut()) {
            *t += *b;
            *b = 0.0;
        }
        self.pending = 0;
    }

    fn finish(mut self) -> Vec<f64> {
        self.flush();
        self.total
    }
}

/// Brute-force projection over `units` work units (samples, or cube-face rows): chunks of
/// `max(min_chunk, ⌈units/64⌉)` units, a function of the sizes only, are summed in parallel by
/// `visit(range, acc)` and the chunk sums are added in chunk order (deterministic for any pool).
pub(crate) fn project_chunked<const C: usize>(
    bands: usize,
    units: usize,
    min_chunk: usize,
    visit: impl Fn(std::ops::Range<usize>, &mut Accumulator<'_, C>) -> Result<(), ShError> + Sync,
) -> Result<Vec<[f64; C]>, ShError> {
    let ev = Evaluator64::new(bands)?;
    let nc = ev.len();
    let chunk = units.div_ceil(64).max(min_chunk).max(1);
    let parts: Vec<Result<Vec<f64>, ShError>> = (0..units.div_ceil(chunk))
        .into_par_iter()
        .map(|ci| {
            let mut acc = Accumulator::<C>::new(&ev);
            visit(ci * chunk..units.min((ci + 1) * chunk), &mut acc)?;
            Ok(acc.finish())
        })
        .collect();
    let mut out = vec![[0.0f64; C]; nc];
    for p in parts {
        let p = p?;
        for (q, o) in out.iter_mut().enumerate() {
            for ch in 0..C {
                o[ch] += p[ch * nc + q];
            }
        }
    }
    Ok(out)
}

/// The projection of `values(k)` at samples `(dirs[k], weights[k])`, `C` channels at once (one
/// basis evaluation per sample): the scalar and RGB entry points below.
fn project_weighted<const C: usize>(
    bands: usize,
    dirs: &[[f64; 3]],
    weights: &[f64],
    values: usize,
    value: impl Fn(usize) -> [f64; C] + Sync,
) -> Result<Vec<[f64; C]>, ShError> {
    check_bands(bands)?;
    check_len("sample weights", dirs.len(), weights.len())?;
    check_len("sample values", dirs.len(), values)?;
    project_chunked::<C>(bands, dirs.len(), 1024, |r, acc| {
        for k in r {
            let (d, w, v) = sample_point(k, dirs, weights, value(k))?;
            acc.add(d, w, v);
        }
        Ok(())
    })
}

fn sample_point<const C: usize>(
    k: usize,
    dirs: &[[f64; 3]],
    weights: &[f64],
    value: [f64; C],
) -> Result<([f64; 3], f64, [f64; C]), ShError> {
    let d = normalize(dirs[k]).map_err(|_| ShError::BadDirectionAt {
        index: k,
        dir: dirs[k],
    })?;
    let w = weights[k];
    if !w.is_finite() {
        return Err(ShError::NonFinite {
            at: format!("sample #{k} weight"),
            value: w,
        });
    }
    if let Some(ch) = value.iter().position(|x| !x.is_finite()) {
        return Err(ShError::NonFinite {
            at: format!("sample #{k} value channel {ch}"),
            value: value[ch],
        });
    }
    Ok((d, w, value))
}

/// Projects weighted scalar samples: `c_lm = Σ_k w_k f_k y_lm(d_k)` (`bands²` coefficients).
///
/// Directions need not be unit (they are normalised; zero or non-finite is an error). Use
/// weights `4π/N` for an equal-area set ([`super::quadrature::spherical_fibonacci`]), the
/// [`super::quadrature::ProductGrid`] weights for exact band-limited projection, or `1/(N pdf)`
/// for Monte Carlo.
pub fn project_samples(
    bands: usize,
    dirs: &[[f64; 3]],
    weights: &[f64],
    values: &[f64],
) -> Result<Vec<f64>, ShError> {
    let c = project_weighted::<1>(bands, dirs, weights, values.len(), |k| [values[k]])?;
    Ok(c.into_iter().map(|v| v[0]).collect())
}

/// RGB twin of [`project_samples`] (the same accumulation with three channels per basis
/// evaluation).
pub fn project_samples_rgb(
    bands: usize,
    dirs: &[[f64; 3]],
    weights: &[f64],
    values: &[[f64; 3]],
) -> Result<Vec<[f64; 3]>, ShError> {
    project_weighted::<3>(bands, dirs, weights, values.len(), |k| values[k])
}
