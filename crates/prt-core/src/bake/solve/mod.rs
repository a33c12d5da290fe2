//! The interreflection solve `(I - K) T = T_direct`.
//!
//! `K = diag(ρ_c) H`, where `H` is the sparse *bounce operator* recorded during the shadowed
//! pass: row `p` holds, for every occluded sample of point `p`, the barycentric weights of the
//! points of the hit triangle divided by `p`'s sample count (kept as the raw hits and
//! interpolated on the fly: [`BounceRows`], `bounce/hits.rs`). Row sums of `H` are the occluded fractions, so
//! `‖K‖_∞ = q <= max ρ`: the transport is non-expansive and for `q < 1` the Neumann series (plain
//! bounce iteration) converges like `q^k`.
//!
//! Plain bounces need `~ln(tol)/ln(q)` iterations: ~1400 at `q = 0.99`, `tol = 1e-6`. The default
//! solver is restarted GMRES (Saad & Schultz 1986) on `I - K`, run in lockstep on every
//! right-hand side (one per SH coefficient and colour channel): it resolves the few slowly
//! decaying modes of stiff cavities in a handful of iterations. The error bound reported is
//! rigorous in the `∞`-norm: `‖T - T*‖_∞ <= β ‖r‖_∞` with the true residual
//! `r = T_direct - (I - K) T` and `β >= ‖(I - K)⁻¹‖_∞`. Since `K >= 0`, `‖K^j‖_∞ = max(K^j 1)`
//! is computable, and `‖(I - K)⁻¹‖ <= (Σ_{j<m} ‖K^j‖) / (1 - ‖K^m‖)` for any `m` with
//! `‖K^m‖ < 1`; we take the best `m <= 32`, stopping once no later `m` can improve it by more
//! than 2x (`K 1` is the row sums; each further power costs a sparse product, which GMRES runs
//! in the same pass as its first products: `InverseBound`, `inverse_bound.rs`). This stays
//! finite where single rows sum to 1 (a point that sees only geometry) as long as light escapes
//! within a few bounces.
//!
//! # Memory and speed at scale
//! GMRES stops on the true residual's max-norm (`‖r‖_∞ <= tol/β`, checked in f64 at the end of
//! every cycle). Within a cycle it only knows the residual's 2-norm. The first cycle aims that
//! at `tol/β`: since `‖r‖_∞ <= ‖r‖_2`, a cycle that gets there passes the check. The residual
//! of a converging solve concentrates on a few points (on the armadillo meshes of docs/performance.md,
//! `‖r‖_2/‖r‖_∞` falls from ~650 to ~3 over the first cycle), so a first target scaled by the
//! starting ratio ended the cycle early, and the extra restart's f64 product cost more than the
//! Krylov steps it saved. A later cycle starts from the concentrated residual, whose ratio then
//! holds: it aims at `tol/β` times half its starting ratio (at least 1), which keeps a solve
//! whose basis fits only a few vectors (restarts every 6 steps at 1.66M points) from
//! over-solving its last cycle. Its Krylov basis is stored in f32 and its restart length
//! shrinks to fit [`SolveSettings::krylov_memory`]; the f32 rounding is corrected by the f64
//! residual of the next cycle (iterative refinement), so the bound stays rigorous. The bake
//! solves in Morton order of the points (`bounce/hits.rs`) so that a product's reads stay local,
//! with every bounce hit located once where [`SolveSettings::located_memory`] allows. A
//! product is bound by its reads of `x`, one row per bounce entry: it runs a block of 512 rows
//! at a time with the block's entries in column order, so each row of `x` the block needs is
//! read once (`bounce/block_product.rs`: 0.185 → 0.145 s per product at 416k points), with the
//! vector instructions of the CPU it runs on; the vectors start on a cache line, so a
//! 16-coefficient f32 row is one line, not two, and large ones lie on huge pages
//! (`solve/line_aligned.rs`); a product of an f32 vector also sums in f32 ([`VectorElement`]).
//!
//! The basis is stored unnormalised, `v_i = s_i ṽ_i` per column with `ṽ_i` in f32 and the
//! factor `s_i` in f64, so the pass that orthogonalises the new direction also writes it as
//! the next basis vector, instead of a third pass that divides by its norm (known only at the
//! end of that pass). The projections follow from `d_i = <w, ṽ_i>`: `h_ij = s_j s_i d_i`, and
//! the remainder is `s_j (w - Σ s_i² d_i ṽ_i)`. `ṽ_{j+1}` is that remainder times a power of
//! two near `1/‖ṽ_j‖` (an exact scaling), so the f32 vectors stay near unit size at any scale
//! of the residual and round exactly as a normalised basis would. Orthogonalisation is
//! classical Gram-Schmidt in two
//! passes over the f64 work vector (all projections, then all subtractions and the new norm,
//! a row at a time in registers, writing only the next f32 basis vector: the f64 remainder is
//! never stored), not modified Gram-Schmidt's two passes per basis vector: its orthogonality (f64 sums against a
//! well-conditioned `I - K`, `‖(I - K)⁻¹‖ <= β`) is below the f32 basis's own, and the error
//! bound never rests on it, only on the true residual; on the armadillo scenes of docs/performance.md
//! both give the same residuals to four digits at every iteration. The dots and norms are
//! summed in parallel over fixed parts of `REDUCE_ROWS` rows (`solve/columns.rs`), added in part order.
//!
//! [`Method::Jacobi`] is the plain bounce iteration `T_{k+1} = T_direct + K T_k` (fixed bounce
//! counts, and for comparison); it stops when the tail estimate `q̂/(1 - q̂) ‖ΔT_k‖_∞` falls
//! below the tolerance, with `q̂ = ‖ΔT_k‖/‖ΔT_{k-1}‖` the observed contraction.
//!
//! Everything is deterministic: matrix-vector products are parallel over fixed blocks of rows
//! (each row is computed on its own, its entries in a fixed order), and every reduction adds its
//! parts in a fixed order.

pub(crate) mod columns;
pub(crate) mod inverse_bound;
pub(crate) mod line_aligned;
pub(crate) mod rows;

use crate::bake::progress::Progress;
use crate::bake::solve::columns::{
    add_columns_many, column_dots_many, column_norms, remainder_norms, scaled_to_f32,
};
use crate::bake::solve::inverse_bound::InverseBound;
use crate::bake::solve::line_aligned::LineAligned;
use rayon::prelude::*;
pub use rows::{BounceRows, VectorElement};
use serde::{Deserialize, Serialize};

/// `out = x - diag(scale) H x` (`scale` per row) for `ncols` interleaved columns
/// (`x[p * ncols + c]`), or `out = diag(scale) H x` with `identity = false`. With `power =
/// Some((u, next))` the same pass also computes `next = diag(scale) H u` for a single f64
/// column (the error bound's next power, [`InverseBound`]): each block of rows reads its
/// entries from memory once for both, the second time from cache.
fn apply<H: BounceRows + ?Sized, T: VectorElement>(
    h: &H,
    scale: &[f64],
    x: &[T],
    ncols: usize,
    identity: bool,
    out: &mut [f64],
    power: Option<(&[f64], &mut [f64])>,
) {
    let rows = h.block_rows().max(1);
    match power {
        None => out
            .par_chunks_mut(ncols * rows)
            .enumerate()
            .for_each(|(b, ob)| apply_block(h, scale, b * rows, x, ncols, identity, ob)),
        Some((u, next)) => out
            .par_chunks_mut(ncols * rows)
            .zip(next.par_chunks_mut(rows))
            .enumerate()
            .for_each(|(b, (ob, nb))| {
                apply_block(h, scale, b * rows, x, ncols, identity, ob);
                apply_block(h, scale, b * rows, u, 1, false, nb);
            }),
    }
}

/// [`apply`] for the rows `first..` of `ob`.
fn apply_block<H: BounceRows + ?Sized, T: VectorElement>(
    h: &H,
    scale: &[f64],
    first: usize,
    x: &[T],
    ncols: usize,
    identity: bool,
    ob: &mut [f64],
) {
    if scale[first..first + ob.len() / ncols]
        .iter()
        .any(|&s| s != 0.0)
    {
        h.gather_block(first, x, ncols, ob);
    }
    for (r, o) in ob.chunks_mut(ncols).enumerate() {
        let p = first + r;
        let s = scale[p];
        if s != 0.0 {
            for oc in o.iter_mut() {
                *oc *= if identity { -s } else { s };
            }
        } else {
            o.fill(0.0);
        }
        if identity {
            for (oc, xc) in o.iter_mut().zip(&x[p * ncols..(p + 1) * ncols]) {
                *oc += (*xc).into();
            }
        }
    }
}

/// Coefficients per interreflection solve (the bake solves its coefficients and colour
/// channels in blocks of at most this many columns).
pub(crate) const SOLVE_BLOCK: usize = 16;

/// Solver choice.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// Restarted GMRES on `I - K` (default).
    Gmres,
    /// Plain bounce iteration.
    Jacobi,
}

/// Solver settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SolveSettings {
    pub method: Method,
    /// Stop when the estimated max error is below `tolerance * max |T_direct|`.
    pub tolerance: f64,
    /// Iteration cap (matrix-vector products, i.e. bounces for Jacobi).
    pub max_iterations: usize,
    /// GMRES restart length (at most: see `krylov_memory`).
    pub restart: usize,
    /// Bytes the GMRES basis may take: the restart length shrinks to fit (at least 2), so a
    /// million-point solve stays in bounded memory.
    #[serde(default = "default_krylov_memory")]
    pub krylov_memory: usize,
    /// Bytes the bake's solve may spend on keeping every bounce hit located (24 per hit:
    /// `bounce::MortonHits::locate_all`), which makes the products faster with the same result
    /// (the solve of the 104k-vertex armadillo: 1.7x); above it, hits are located on every
    /// product. `prtbake` sets it to what its memory limit leaves beyond the plan's estimate.
    #[serde(default = "default_located_memory")]
    pub located_memory: u64,
    /// `Some(f)`: the bake loosens `tolerance` to `f` times the direct transfer's noise (RMS
    /// standard error per coefficient of the traced points) where that is larger, so the solve
    /// stops once its rigorous error bound is a fraction `f` of the noise the bake has anyway
    /// (a max-norm bound of `f = 0.1` times the RMS noise adds at most 0.5% to the RMS total in
    /// quadrature, `√(1 + f²)`) instead of iterating to a precision the transfer does not have.
    /// `None`: `tolerance` alone.
    #[serde(default)]
    pub noise_fraction: Option<f64>,
}

fn default_krylov_memory() -> usize {
    1 << 30
}

fn default_located_memory() -> u64 {
    2 << 30
}

impl Default for SolveSettings {
    fn default() -> Self {
        SolveSettings {
            method: Method::Gmres,
            tolerance: 1e-6,
            max_iterations: 5000,
            restart: 30,
            krylov_memory: default_krylov_memory(),
            located_memory: default_located_memory(),
            noise_fraction: None,
        }
    }
}

/// What the solve did.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct SolveStats {
    /// Matrix-vector products (bounces for Jacobi), summed over column blocks.
    pub iterations: usize,
    /// `‖T_direct - (I - K) T‖_∞` of the returned solution.
    pub residual: f64,
    /// Bound on the max error of the returned solution, `β residual`; the tail estimate where
    /// no power `K^m`, `m <= 32`, has norm below 1 (a closed cavity of albedo 1); else `None`.
    pub error_bound: Option<f64>,
    /// `q = ‖K‖_∞`, the largest row sum of the bounce operator.
    pub contraction: f64,
    /// `β`, the bound on `‖(I - K)⁻¹‖_∞` (see the module docs).
    pub inverse_bound: Option<f64>,
    /// Jacobi only: the stopping rule's estimate of the remaining tail, `q̂/(1-q̂) ‖ΔT‖_∞`.
    pub tail_estimate: Option<f64>,
    /// True if the tolerance was met within the iteration cap.
    pub converged: bool,
}

impl SolveStats {
    /// The stats of two solves taken together (column blocks of one bake): iterations summed,
    /// residuals and bounds the larger, converged if both did.
    pub fn combine(self, other: SolveStats) -> SolveStats {
        SolveStats {
            iterations: self.iterations + other.iterations,
            residual: self.residual.max(other.residual),
            error_bound: self
                .error_bound
                .zip(other.error_bound)
                .map(|(x, y)| x.max(y)),
            contraction: self.contraction.max(other.contraction),
            inverse_bound: self
                .inverse_bound
                .zip(other.inverse_bound)
                .map(|(x, y)| x.max(y)),
            tail_estimate: self
                .tail_estimate
                .zip(other.tail_estimate)
                .map(|(x, y)| x.max(y)),
            converged: self.converged && other.converged,
        }
    }
}

/// Solves `(I - diag(scale) H) x = b` for `ncols` interleaved right-hand sides (`b[p * ncols + c]`).
/// With `fixed_bounces = Some(n)` computes exactly `n` bounces (`Σ_{k<=n} K^k b`) by Jacobi.
pub fn solve<H: BounceRows + ?Sized>(
    h: &H,
    scale: &[f64],
    b: &[f64],
    ncols: usize,
    settings: &SolveSettings,
    fixed_bounces: Option<usize>,
) -> (Vec<f64>, SolveStats) {
    solve_with_progress(h, scale, b, ncols, settings, fixed_bounces, &|_| {})
}

/// As [`solve`], calling `progress` after every iteration (a product with `K`), phase
/// `"solve"`, `done` the iterations so far of `total` (the cap: `max_iterations`, or the fixed
/// bounce count). A bake's progress callback is where its caller can cancel it (the Python
/// module unwinds from it on Ctrl-C), so the solve stays cancellable between iterations.
pub fn solve_with_progress<H: BounceRows + ?Sized>(
    h: &H,
    scale: &[f64],
    b: &[f64],
    ncols: usize,
    settings: &SolveSettings,
    fixed_bounces: Option<usize>,
    progress: &(dyn Fn(Progress) + Sync),
) -> (Vec<f64>, SolveStats) {
    let np = h.rows();
    assert_eq!(b.len(), np * ncols);
    // K 1, the scaled row sums (in parallel: a row sum is a random read on a big mesh). A
    // product of the bound reads it at random: on huge pages where large (`solve/line_aligned.rs`).
    let mut k1 = LineAligned::<f64>::zeroed(np);
    k1.par_iter_mut()
        .enumerate()
        .for_each(|(p, u)| *u = scale[p] * h.row_sum(p));
    let q = k1.iter().fold(0.0, |a: f64, &u| a.max(u));
    let bmax = b.iter().fold(0.0f64, |a, &x| a.max(x.abs()));
    let tol = settings.tolerance * bmax;
    let mut bound = InverseBound::new(k1, 32);
    let (x, iterations, converged, tail, residual) = match (fixed_bounces, settings.method) {
        (Some(n), _) => jacobi(h, scale, b, ncols, (0.0, n), progress),
        (None, Method::Jacobi) => {
            jacobi(h, scale, b, ncols, (tol, settings.max_iterations), progress)
        }
        (None, Method::Gmres) => {
            let problem = GmresProblem {
                h,
                scale,
                b,
                nc: ncols,
                tol,
                settings,
                progress,
            };
            let r = gmres(&problem, &mut bound);
            (r.x, r.iterations, r.converged, None, Some(r.residual))
        }
    };
    let inverse_bound = bound.finish(|u, next| apply(h, scale, u, 1, false, next, None));
    // The true residual `‖T_direct - (I - K) T‖_∞` (GMRES computes it as its stopping test).
    let residual = residual.unwrap_or_else(|| {
        let mut r = vec![0.0; b.len()];
        apply(h, scale, &x, ncols, true, &mut r, None);
        r.iter()
            .zip(b)
            .fold(0.0f64, |a, (ri, bi)| a.max((bi - ri).abs()))
    });
    let bound = inverse_bound.map(|beta| beta * residual);
    // The rigorous bound where it exists; the tail estimate otherwise (Jacobi only).
    let error_bound = bound.or(tail);
    let converged = match fixed_bounces {
        Some(_) => error_bound.is_some_and(|e| e <= tol.max(f64::MIN_POSITIVE)) || bmax == 0.0,
        None => converged,
    };
    (
        x,
        SolveStats {
            iterations,
            residual,
            error_bound,
            contraction: q,
            inverse_bound,
            tail_estimate: tail,
            converged,
        },
    )
}

/// Plain bounces. Returns `(x, bounces, converged, tail estimate, None)` (no residual: the
/// caller computes it).
/// `(tol, max_bounces)`: stop once the tail estimate is below `tol`, or after `max_bounces`.
fn jacobi<H: BounceRows + ?Sized>(
    h: &H,
    scale: &[f64],
    b: &[f64],
    ncols: usize,
    (tol, max_bounces): (f64, usize),
    progress: &(dyn Fn(Progress) + Sync),
) -> (Vec<f64>, usize, bool, Option<f64>, Option<f64>) {
    let mut x = b.to_vec();
    let mut u = b.to_vec();
    let mut next = vec![0.0; b.len()];
    let mut prev_norm: Option<f64> = None;
    let mut tail = None;
    let mut k = 0;
    while k < max_bounces {
        apply(h, scale, &u, ncols, false, &mut next, None);
        std::mem::swap(&mut u, &mut next);
        k += 1;
        solve_tick(progress, k, max_bounces);
        let norm = u.iter().fold(0.0f64, |a, &v| a.max(v.abs()));
        for (xi, ui) in x.iter_mut().zip(&u) {
            *xi += ui;
        }
        if norm == 0.0 {
            return (x, k, true, Some(0.0), None);
        }
        if let Some(pn) = prev_norm {
            let qh = (norm / pn).min(1.0);
            tail = (qh < 1.0).then(|| qh / (1.0 - qh) * norm);
            if tail.is_some_and(|t| t <= tol) {
                return (x, k, true, tail, None);
            }
        }
        prev_norm = Some(norm);
    }
    (x, k, false, tail, None)
}

/// The GMRES restart length for `len`-entry vectors: the settings' `restart`, shortened so that
/// the Krylov basis (`restart + 1` vectors of f32) fits in `krylov_memory` bytes, at least 2.
pub fn restart_length(s: &SolveSettings, len: usize) -> usize {
    let fit = s.krylov_memory / (len * 4).max(1);
    s.restart.max(1).min(fit.saturating_sub(1)).max(2)
}

/// The least residual reduction one GMRES cycle aims at (its f32 basis resolves ~1e-7).
const CYCLE_REDUCTION: f64 = 1e-6;

/// A GMRES problem: `(I - diag(scale) H) x = b` for `nc` interleaved right-hand sides, to the
/// max-norm error `tol` (see [`gmres`]).
struct GmresProblem<'a, H: ?Sized> {
    h: &'a H,
    scale: &'a [f64],
    b: &'a [f64],
    nc: usize,
    tol: f64,
    settings: &'a SolveSettings,
    /// Called after every iteration ([`solve_with_progress`]).
    progress: &'a (dyn Fn(Progress) + Sync),
}

/// Reports iteration `done` of at most `total` to `progress` (phase `solve`).
fn solve_tick(progress: &(dyn Fn(Progress) + Sync), done: usize, total: usize) {
    progress(Progress {
        phase: "solve",
        done,
        total,
    });
}

/// What [`gmres`] returns.
struct GmresResult {
    x: Vec<f64>,
    /// Sparse products (Arnoldi steps) taken.
    iterations: usize,
    converged: bool,
    /// The true residual's max-norm at the end.
    residual: f64,
}

/// Lockstep restarted GMRES: one Krylov space per column, one shared sparse product per step.
/// Stops when every column's true residual (recomputed in f64 at each restart) has max-norm at
/// most `tol_inf = tol/β` (`bound`, whose powers its first products compute). Within a cycle
/// the Arnoldi residual is a 2-norm; the cycle stops at the 2-norm that, at the ratio
/// `‖r‖_2 / ‖r‖_∞` of its starting residual, means half of `tol_inf` (the bound
/// `‖r‖_∞ <= ‖r‖_2` would ask up to `√N` times more). The basis is stored in f32
/// (half the memory; its rounding, `~6e-8` of the cycle's residual, is corrected by the f64
/// true residual of the next cycle: iterative refinement).
fn gmres<H: BounceRows + ?Sized>(p: &GmresProblem<H>, bound: &mut InverseBound) -> GmresResult {
    let GmresProblem {
        b,
        nc,
        tol,
        settings,
        ..
    } = *p;
    let m = restart_length(settings, b.len());
    let mut x = LineAligned::<f64>::zeroed(b.len());
    let mut iterations = 0;
    // One work vector: the residual at a restart, then each new Krylov direction (the residual
    // is in the basis by then).
    let mut w = LineAligned::<f64>::zeroed(b.len());
    let mut spare: Vec<LineAligned<f32>> = Vec::new();
    let mut cycles = 0;
    loop {
        // The true residual b - (I - K) x: b itself while x = 0.
        let r: &[f64] = if cycles == 0 {
            b
        } else {
            true_residual(p, &x, &mut w);
            &w
        };
        cycles += 1;
        let (beta, rinf) = column_norms(r, nc);
        let res = rinf.iter().fold(0.0f64, |a, &e| a.max(e));
        let converged = res <= bound.residual_tolerance(tol);
        if converged || iterations >= settings.max_iterations {
            // The basis and work vector go before `x` is copied out: the copy is not a peak.
            drop((spare, w));
            return GmresResult {
                x: x.to_vec(),
                iterations,
                converged,
                residual: res,
            };
        }
        let ratio = cycle_ratios(cycles, &beta, &rinf);
        let tol2 = |bound: &InverseBound, k: usize| {
            (bound.residual_tolerance(tol) * ratio[k]).max(CYCLE_REDUCTION * beta[k])
        };
        let inv = reciprocals(&beta);
        // A vector for the basis: a spare one where there is one.
        let mut new_vector = || spare.pop().unwrap_or_else(|| LineAligned::zeroed(b.len()));
        // The basis in f32, unnormalised: `v_i = s_i ṽ_i` per column (`basis[i]` is ṽ_i,
        // `s[i]` is s_i; see the module docs), and `len` the norm of the newest ṽ.
        let mut basis: Vec<LineAligned<f32>> = Vec::with_capacity(m + 1);
        let mut s: Vec<Vec<f64>> = Vec::with_capacity(m + 1);
        let mut v0 = new_vector();
        scaled_to_f32(r, nc, &inv, &mut v0);
        basis.push(v0);
        s.push(vec![1.0; nc]);
        let mut len = vec![1.0f64; nc];
        // Hessenberg columns per RHS: hess[j][k] holds rows 0..=j+1 of column j for RHS k.
        let mut hess: Vec<Vec<Vec<f64>>> = Vec::with_capacity(m);
        let mut rot: Vec<Vec<(f64, f64)>> = Vec::with_capacity(m);
        let mut g: Vec<Vec<f64>> = beta.iter().map(|&bt| vec![bt]).collect();
        let mut steps = 0;
        for j in 0..m {
            // w = (I - K) ṽ_j, so (I - K) v_j = s_j w; and the bound's next power if it
            // needs one.
            product_and_power(p, &basis[j], &mut w, bound);
            iterations += 1;
            solve_tick(p.progress, iterations, settings.max_iterations);
            // Classical Gram-Schmidt: all projections from one pass over `w`, all subtractions
            // (with the new norm and the next basis vector; `w` itself is left as it was, the
            // remainder is only needed as that vector) in a second; modified Gram-Schmidt
            // reads `w` twice per basis vector. See the module docs for why its orthogonality
            // suffices here. With d_i = <w, ṽ_i>: h_ij = <s_j w, v_i> = s_j s_i d_i, and
            // s_j w - Σ h_ij v_i = s_j (w - Σ s_i² d_i ṽ_i).
            let vs: Vec<&[f32]> = basis.iter().map(|v| &v[..]).collect();
            let d = column_dots_many(&w, &vs, nc);
            let minus: Vec<Vec<f64>> = (d.iter().zip(&s))
                .map(|(di, si)| (0..nc).map(|k| -si[k] * si[k] * di[k]).collect())
                .collect();
            let c = power_of_two_scales(&len);
            // The cycle's last possible step needs no next vector (the basis then holds at
            // most `m`, as `restart_length` budgets).
            let last = j + 1 == m || iterations >= settings.max_iterations;
            let mut next = (!last).then(&mut new_vector);
            let copy = next.as_deref_mut().map(|v| (v, &c[..]));
            let norm = remainder_norms(&w, &minus, &vs, nc, copy);
            let mut col = hessenberg_column(&d, &s, j, nc);
            let hn: Vec<f64> = (0..nc).map(|k| s[j][k] * norm[k]).collect();
            let rj = (0..nc)
                .map(|k| {
                    col[k][j + 1] = hn[k];
                    givens_step(&mut col[k], rot.iter().map(|r| r[k]), &mut g[k], j)
                })
                .collect();
            rot.push(rj);
            hess.push(col);
            steps = j + 1;
            let done = (0..nc).all(|k| g[k][j + 1].abs() <= tol2(bound, k));
            let next = match next {
                Some(v) if !done => v,
                v => {
                    spare.extend(v);
                    break;
                }
            };
            // v_{j+1} = (s_j w_new) / h_{j+1,j} = ṽ_{j+1} / (c ‖w_new‖).
            len = (0..nc).map(|k| c[k] * norm[k]).collect();
            s.push(
                (0..nc)
                    .map(|k| if hn[k] > 1e-300 { 1.0 / len[k] } else { 0.0 })
                    .collect(),
            );
            basis.push(next);
        }
        // x += V y.
        let yi = back_substitute(&hess, &g, &s, steps, nc);
        let vs: Vec<&[f32]> = basis.iter().take(steps).map(|v| &v[..]).collect();
        add_columns_many(&mut x, &yi, &vs, nc);
        spare.append(&mut basis); // the next cycle's vectors (every entry is overwritten)
    }
}

/// `w = b - (I - K) x`, the true residual of `x` (in f64).
fn true_residual<H: BounceRows + ?Sized>(p: &GmresProblem<H>, x: &[f64], w: &mut [f64]) {
    apply(p.h, p.scale, x, p.nc, true, w, None);
    for (ri, bi) in w.iter_mut().zip(p.b) {
        *ri = bi - *ri;
    }
}

/// `w = (I - K) v`, with the next power of the inverse's bound from the same pass over `H` while
/// the bound needs one.
fn product_and_power<H: BounceRows + ?Sized>(
    p: &GmresProblem<H>,
    v: &[f32],
    w: &mut [f64],
    bound: &mut InverseBound,
) {
    if bound.done {
        apply(p.h, p.scale, v, p.nc, true, w, None);
    } else {
        let (u, next) = bound.power_vectors();
        apply(p.h, p.scale, v, p.nc, true, w, Some((u, next)));
        bound.take_next();
    }
}

/// `1/β` per column (0 for a zero residual): the first basis vector's scale.
fn reciprocals(beta: &[f64]) -> Vec<f64> {
    beta.iter()
        .map(|&bt| if bt > 0.0 { 1.0 / bt } else { 0.0 })
        .collect()
}

/// Column `j` of every right-hand side's Hessenberg matrix, rows `0..=j` (row `j + 1`, the new
/// norm, is left 0): `h_ij = s_j s_i d_i`, `[column][row]`.
fn hessenberg_column(d: &[Vec<f64>], s: &[Vec<f64>], j: usize, nc: usize) -> Vec<Vec<f64>> {
    let mut col = vec![vec![0.0; j + 2]; nc];
    for (i, (di, si)) in d.iter().zip(s).enumerate() {
        for k in 0..nc {
            col[k][i] = s[j][k] * si[k] * di[k];
        }
    }
    col
}

/// Per column, the factor of a cycle's target on its residual 2-norm: the target is each
/// column's residual 2-norm at `tol_inf`, which bounds the max-norm; a later cycle's is scaled
/// by half its starting ratio `‖r‖_2/‖r‖_∞` (`beta`, `rinf`; see the module docs). Its floor
/// (in [`gmres`]): an f32 basis resolves a reduction of about 1e-7 within one cycle, so a cycle
/// ends at `CYCLE_REDUCTION` and the next restarts from the f64 residual.
fn cycle_ratios(cycles: usize, beta: &[f64], rinf: &[f64]) -> Vec<f64> {
    beta.iter()
        .zip(rinf)
        .map(|(&b, &ri)| {
            if cycles == 1 || ri == 0.0 {
                1.0
            } else {
                (0.5 * b / ri).max(1.0)
            }
        })
        .collect()
}

/// Per column, the power of two near `1/len` that scales the next basis vector ṽ_{j+1} (exact;
/// it keeps the f32 vectors near unit size, whatever the residual's scale).
fn power_of_two_scales(len: &[f64]) -> Vec<f64> {
    len.iter()
        .map(|&l| {
            if l > 0.0 && l.is_finite() {
                2f64.powi(-(l.log2().round() as i32))
            } else {
                1.0
            }
        })
        .collect()
}

/// One column's Hessenberg column `col` (rows `0..=j+1`) through the previous Givens rotations
/// `rot`, then a new one zeroing its subdiagonal, applied to the column's residual vector `g`
/// too (its entry `j + 1` pushed): the new rotation `(c, s)`.
fn givens_step(
    col: &mut [f64],
    rot: impl Iterator<Item = (f64, f64)>,
    g: &mut Vec<f64>,
    j: usize,
) -> (f64, f64) {
    for (i, (c, sn)) in rot.enumerate() {
        let (a, bb) = (col[i], col[i + 1]);
        col[i] = c * a + sn * bb;
        col[i + 1] = -sn * a + c * bb;
    }
    let (a, bb) = (col[j], col[j + 1]);
    let den = a.hypot(bb);
    let (c, sn) = if den > 0.0 {
        (a / den, bb / den)
    } else {
        (1.0, 0.0)
    };
    col[j] = den;
    col[j + 1] = 0.0;
    let gj = g[j];
    g[j] = c * gj;
    g.push(-sn * gj);
    (c, sn)
}

/// Back substitution per column of the triangular `hess` against `g`, over `steps` steps: the
/// coefficients `y_i s_i` of the unnormalised basis vectors ṽ_i, `[step][column]`.
fn back_substitute(
    hess: &[Vec<Vec<f64>>],
    g: &[Vec<f64>],
    s: &[Vec<f64>],
    steps: usize,
    nc: usize,
) -> Vec<Vec<f64>> {
    let mut y = vec![vec![0.0; steps]; nc];
    for k in 0..nc {
        for i in (0..steps).rev() {
            let mut acc = g[k][i];
            for jj in i + 1..steps {
                acc -= hess[jj][k][i] * y[k][jj];
            }
            let d = hess[i][k][i];
            y[k][i] = if d != 0.0 { acc / d } else { 0.0 };
        }
    }
    (0..steps)
        .map(|i| (0..nc).map(|k| y[k][i] * s[i][k]).collect())
        .collect()
}

#[cfg(test)]
mod tests;
