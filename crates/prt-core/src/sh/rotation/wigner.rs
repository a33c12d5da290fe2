//! The band blocks of a general rotation: Euler angles from the quaternion's Cayley-Klein
//! parameters and Wigner's small `d` by the recursion of Gumerov & Duraiswami (2015), as in the
//! module docs of [`super`].

use super::block_offset;
use glam::DQuat;

/// `sgn` of Gumerov & Duraiswami (2015), eq. 44: `+1` for `m >= 0` (including 0), else `-1`.
#[inline]
fn sgn(m: i64) -> f64 {
    if m >= 0 {
        1.0
    } else {
        -1.0
    }
}

/// All blocks of the rotation `q` (unit quaternion), concatenated as in [`ShRotation`].
///
/// `R = R_z(α) R_y(β) R_z(γ)` (ZYZ, active), so `B_l = Z_l(α) Y_l(β) Z_l(γ)`: the z factors are
/// the cheap `(m, -m)` pair rotations and `Y_l(β)` is the real form of Wigner's `d^l(β)`,
/// computed by the recursion of Gumerov & Duraiswami (2015) for `H^{m',m}_l(β)`.
///
/// The angles come from the Cayley-Klein parameters of `q = (w, x, y, z)` (Boyle's convention):
/// `R_a = w + i z = cos(β/2) e^{i(α+γ)/2}`, `R_b = y - i x = sin(β/2) e^{i(α-γ)/2}` (expand
/// `q_z(α) q_y(β) q_z(γ)`). So `cos β = |R_a|² - |R_b|²`, `sin β = 2|R_a||R_b|`,
/// `(1 ∓ cos β)/2 = |R_b|², |R_a|²` without cancellation, and `α = arg R_a + arg R_b`,
/// `γ = arg R_a - arg R_b`. Near `β = 0` (or `π`) only `α + γ` (or `α - γ`) is meaningful, and it
/// is exactly what `arg R_a` (or `arg R_b`) carries: the other phase multiplies `|R_b|` (or
/// `|R_a|`) and is set to 0 when that vanishes. No gimbal problem, no `acos`.
pub(super) fn wigner_blocks(bands: usize, q: DQuat) -> Vec<f64> {
    let angles = HalfAngles::of(q);
    let (cs_alpha, cs_gamma) = (
        multiples(angles.e_alpha, bands),
        multiples(angles.e_gamma, bands),
    );
    // One extra degree: the H^{1,m}_l row reads H^{0,m}_{l+1}.
    let q0 = h0_table(bands + 1, &angles);
    let mut data = vec![0.0; block_offset(bands)];
    data[0] = 1.0;
    let mut h = Vec::new();
    for l in 1..bands {
        let w = 2 * l + 1;
        h_wedge(l, &q0, &angles, &mut h);
        let out = &mut data[block_offset(l)..][..w * w];
        real_y_block(l, &h, out);
        z_rotations(l, out, &cs_alpha, &cs_gamma);
    }
    data
}

/// The rotation's angles as the recursion needs them, from `(cos β/2, sin β/2)`.
struct HalfAngles {
    /// `(1 + cos β)/2`, `(1 - cos β)/2`.
    cos2: f64,
    sin2: f64,
    sin_b: f64,
    /// `|cos β| = 1 - x_t`, `x_sign` its sign.
    x_sign: f64,
    x_t: f64,
    /// `e^{iα}`, `e^{iγ}`.
    e_alpha: (f64, f64),
    e_gamma: (f64, f64),
}

impl HalfAngles {
    fn of(q: DQuat) -> Self {
        let (a_re, a_im, b_re, b_im) = (q.w, q.z, q.y, -q.x);
        let (ra, rb) = (a_re.hypot(a_im), b_re.hypot(b_im));
        let norm = ra.hypot(rb);
        let (ra, rb) = (ra / norm, rb / norm);
        // Every trigonometric quantity comes from (cos β/2, sin β/2) with full *relative*
        // precision: (1 ± cos β)/2, sin β, and |cos β| only as 1 - t with t = 1 - |cos β| kept
        // separately (see `legendre_q_table`). A float cos β near ±1 carries an absolute error
        // ~1e-16, i.e. an angle error ~1e-16/sin β that a Legendre recurrence in cos β applies
        // coherently while the other quantities use the exact angle: measured, that
        // inconsistency raised the orthogonality error at small β to 5e-13.
        let s2 = ra * ra + rb * rb;
        let (cos2, sin2) = (ra * ra / s2, rb * rb / s2); // (1 + cos β)/2, (1 - cos β)/2
        let sin_b = 2.0 * ra * rb / s2;
        let (x_sign, x_t) = if cos2 >= sin2 {
            (1.0, 2.0 * sin2)
        } else {
            (-1.0, 2.0 * cos2)
        };
        // Unit phases e^{i arg R_a}, e^{i arg R_b} (1 where the modulus vanishes), then
        // e^{iα} = e^{i arg R_a} e^{i arg R_b}, e^{iγ} = e^{i arg R_a} e^{-i arg R_b}.
        let unit = |re: f64, im: f64| {
            let r = re.hypot(im);
            if r > 0.0 {
                (re / r, im / r)
            } else {
                (1.0, 0.0)
            }
        };
        let (ua, ub) = (unit(a_re, a_im), unit(b_re, b_im));
        HalfAngles {
            cos2,
            sin2,
            sin_b,
            x_sign,
            x_t,
            e_alpha: unit(ua.0 * ub.0 - ua.1 * ub.1, ua.1 * ub.0 + ua.0 * ub.1),
            e_gamma: unit(ua.0 * ub.0 + ua.1 * ub.1, ua.1 * ub.0 - ua.0 * ub.1),
        }
    }
}

/// `Q_l^m(cos β)` for `l < nq` at `l(l+1)/2 + m`.
///
/// H^{0,m}_l(β) = (-1)^m √((l-|m|)!/(l+|m|)!) P_l^{|m|}(cos β) (GD eq. 32, P with the
/// Condon-Shortley phase) is the unit-normalised Legendre function Q_l^m(cos β) without that
/// phase. It is recurred from an exact Q_0^0 = 1 rather than taken from the basis evaluator,
/// whose 1/√(4π) normalisation would have to be divided out again: such fixed roundings,
/// like inconsistent trigonometric inputs, bias every block's norm the same way, and a chain
/// of rotations accumulates the bias (measured over 10^4 chained 17-band rotations: 6.8e-12
/// with the evaluator and a float cos β, 1.1e-12 now). Sectoral values ~sin^m β are not
/// rescaled; they underflow only where they are negligible, for l below ~1900.
fn h0_table(nq: usize, angles: &HalfAngles) -> Vec<f64> {
    let mut q0 = vec![0.0; nq * (nq + 1) / 2];
    let tri = |l: usize, m: usize| l * (l + 1) / 2 + m;
    legendre_q_table(nq, angles.sin_b, angles.x_t, &mut q0);
    if angles.x_sign < 0.0 {
        // Q_l^m(-x) = (-1)^{l+m} Q_l^m(x).
        for l in 0..nq {
            for m in 0..=l {
                if (l + m) % 2 == 1 {
                    q0[tri(l, m)] = -q0[tri(l, m)];
                }
            }
        }
    }
    q0
}

/// `H^{m',m}_l(β)` of band `l` on the wedge `m >= |m'|` into `h` (`h[(m' + l) w + (m + l)]`,
/// `w = 2l + 1`; zero elsewhere), by GD's recursion from the `H^{0,m}` of `q0`
/// ([`h0_table`]).
fn h_wedge(l: usize, q0: &[f64], angles: &HalfAngles, h: &mut Vec<f64>) {
    let &HalfAngles {
        cos2, sin2, sin_b, ..
    } = angles;
    let tri = |l: usize, m: usize| l * (l + 1) / 2 + m;
    let h0 = |l: i64, m: i64| q0[tri(l as usize, m as usize)];
    let n = l as i64;
    let w = 2 * l + 1;
    let at = |mp: i64, m: i64| ((mp + n) as usize) * w + (m + n) as usize;
    h.clear();
    h.resize(w * w, 0.0);
    // GD eqs. 38-46 coefficients; d_l^m for m = -l..=l at dv[m + l] (d_l^l = 0).
    let a = |n: i64, m: i64| {
        (((n + m + 1) * (n - m + 1)) as f64 / ((2 * n + 1) * (2 * n + 3)) as f64).sqrt()
    };
    let b = |n: i64, m: i64| {
        sgn(m) * (((n - m - 1) * (n - m)) as f64 / ((2 * n - 1) * (2 * n + 1)) as f64).sqrt()
    };
    let dv: Vec<f64> = (-n..=n)
        .map(|m| 0.5 * sgn(m) * (((n - m) * (n + m + 1)) as f64).sqrt())
        .collect();
    let d = |m: i64| dv[(m + n) as usize];
    // Step 1: the m' = 0 row.
    for m in 0..=n {
        h[at(0, m)] = h0(n, m);
    }
    // Step 2, GD eq. 41: the m' = 1 row from degree l+1.
    let b0 = b(n + 1, 0);
    for m in 1..=n {
        h[at(1, m)] = (b(n + 1, -m - 1) * sin2 * h0(n + 1, m + 1)
            - b(n + 1, m - 1) * cos2 * h0(n + 1, m - 1)
            - a(n, m) * sin_b * h0(n + 1, m))
            / b0;
    }
    // Step 3, GD eq. 50 upwards in m' (the wedge m >= m' >= 0); H^{m', l+1} = 0 (d(l) = 0).
    for mp in 1..n {
        let (dm1, div) = (d(mp - 1), d(mp));
        for m in (mp + 1)..=n {
            let up = if m < n { d(m) * h[at(mp, m + 1)] } else { 0.0 };
            h[at(mp + 1, m)] = (dm1 * h[at(mp - 1, m)] - d(m - 1) * h[at(mp, m - 1)] + up) / div;
        }
    }
    // Step 4, GD eq. 50 downwards in m' (the wedge m >= -m' > 0).
    for mp in (-(n - 1)..=0).rev() {
        let (d0, div) = (d(mp), d(mp - 1));
        for m in (1 - mp)..=n {
            let up = if m < n { d(m) * h[at(mp, m + 1)] } else { 0.0 };
            h[at(mp - 1, m)] = (d0 * h[at(mp + 1, m)] + d(m - 1) * h[at(mp, m - 1)] - up) / div;
        }
    }
}

/// The real form of band `l`'s y rotation into `out` (`w × w`) from its wedge `h` ([`h_wedge`]).
fn real_y_block(l: usize, h: &[f64], out: &mut [f64]) {
    let n = l as i64;
    let w = 2 * l + 1;
    let at = |mp: i64, m: i64| ((mp + n) as usize) * w + (m + n) as usize;
    let sqrt2 = std::f64::consts::SQRT_2;
    // Real form of the y rotation. With y_lm = √2 Re Y_l^m, y_l,-m = √2 Im Y_l^m (m > 0) and
    // Y_l^{-m} = (-1)^m conj(Y_l^m), a y rotation keeps cos-type (m >= 0) and sin-type
    // (m < 0) functions apart; for m, m' > 0:
    //   Y[m][m'] = d_{mm'} + (-1)^{m'} d_{m,-m'},  Y[-m][-m'] = d_{mm'} - (-1)^{m'} d_{m,-m'},
    //   Y[m][0] = √2 d_{m0},  Y[0][m'] = √2 d_{0m'},  Y[0][0] = d_00.
    // With d_{m'm} = ε_{m'} ε_{-m} H^{m',m} (GD eq. 7; ε_k = (-1)^k for k > 0, else 1) this is
    //   Y[±m][±m'] = (-1)^m (H^{m,m'} ± H^{m,-m'}),  Y[m][0] = (-1)^m √2 H^{m,0},
    //   Y[0][m'] = √2 H^{0,m'},
    // and the symmetries H^{m',m} = H^{m,m'} = H^{-m',-m} (GD eq. 34) map every H needed
    // into the wedge.
    let wedge = |mp: i64, m: i64| h[at(mp, m)];
    out[at(0, 0)] = wedge(0, 0);
    for m in 1..=n {
        let sign = if m % 2 == 0 { 1.0 } else { -1.0 };
        out[at(m, 0)] = sign * sqrt2 * wedge(0, m);
        out[at(0, m)] = sqrt2 * wedge(0, m);
        for mp in 1..=n {
            // H^{m,m'} and H^{m,-m'} = H^{-m,m'} = H^{-m',m}.
            let (pp, pm) = if mp >= m {
                (wedge(m, mp), wedge(-m, mp))
            } else {
                (wedge(mp, m), wedge(-mp, m))
            };
            out[at(m, mp)] = sign * (pp + pm);
            out[at(-m, -mp)] = sign * (pp - pm);
        }
    }
}

/// `B = Z(α) Y Z(γ)` in place on band `l`'s block `out`: Z mixes each (m, -m) pair by
/// (cos mα, sin mα), see `from_z_cos_sin`.
fn z_rotations(l: usize, out: &mut [f64], cs_alpha: &[(f64, f64)], cs_gamma: &[(f64, f64)]) {
    let w = 2 * l + 1;
    for m in 1..=l {
        let (c, s) = cs_alpha[m];
        let (lo, hi) = out.split_at_mut((l + m) * w);
        let (rp, rn) = (&mut hi[..w], &mut lo[(l - m) * w..][..w]);
        for (p, q) in rp.iter_mut().zip(rn.iter_mut()) {
            (*p, *q) = (c * *p - s * *q, s * *p + c * *q);
        }
    }
    for row in out.chunks_exact_mut(w) {
        for m in 1..=l {
            let (c, s) = cs_gamma[m];
            let (p, q) = (row[l + m], row[l - m]);
            row[l + m] = c * p + s * q;
            row[l - m] = c * q - s * p;
        }
    }
}

/// `(cos mα, sin mα)` for `m = 0..n` from the unit complex number `e = (cos α, sin α)`.
///
/// For quarter turns (`e` exactly ±1 or ±i) by complex multiplication, which is then exact;
/// otherwise as `sin_cos(mα)`: a repeated product would let `|e^{imα}|` drift by ~m ulps in a
/// consistent direction, and a long chain of rotations accumulates that as a norm change
/// (measured after 10^4 chained 17-band rotations: 2.6e-12 with the product, 1.1e-12 without).
pub(super) fn multiples(e: (f64, f64), n: usize) -> Vec<(f64, f64)> {
    let quarter = (e.0 == 0.0 || e.1 == 0.0) && e.0.abs() + e.1.abs() == 1.0;
    let angle = e.1.atan2(e.0);
    let (mut c, mut s) = (1.0, 0.0);
    (0..n)
        .map(|m| {
            if quarter {
                let cs = (c, s);
                (c, s) = (e.0 * c - e.1 * s, e.1 * c + e.0 * s);
                cs
            } else {
                let (sm, cm) = (m as f64 * angle).sin_cos();
                (cm, sm)
            }
        })
        .collect()
}

/// Unit-normalised associated Legendre functions `Q_l^m(x)`, `0 <= m <= l < n`, at
/// `x = 1 - t` (`0 <= t <= 1`, so `x >= 0`), `s = √(1-x²)`, into `q[l(l+1)/2 + m]`.
///
/// `Q_m^m = √((2m-1)/(2m)) s Q_{m-1}^{m-1}`, `Q_{m+1}^m = √(2m+1) x Q_m^m`,
/// `c_l Q_l^m = a_l x Q_{l-1}^m - b_l Q_{l-2}^m` with `a_l = 2l-1`, `b_l = √((l-1)²-m²)`,
/// `c_l = √(l²-m²)`. Near `x = 1` the three-term form subtracts terms ~2l times larger than the
/// result and loses `t` below the rounding of `x`; there (`t < 1/2`) the recurrence carries the
/// differences `Δ_l = Q_l - Q_{l-1}` instead (Reinsch's modification, known from Chebyshev sums
/// near ±1; Oliver, "An error analysis of the modified Clenshaw method for evaluating Chebyshev
/// and Fourier series", J. Inst. Maths Applics 20 (1977) 379):
/// `Δ_l = (b_l/c_l) Δ_{l-1} + g_l Q_{l-1}`,
/// `g_l = (m²/(l + c_l) + m²/(l - 1 + b_l) - a_l t) / c_l`, which uses `a_l - b_l - c_l` in the
/// cancellation-free form `(l - c_l) + (l - 1 - b_l)`.
fn legendre_q_table(n: usize, s: f64, t: f64, q: &mut [f64]) {
    let tri = |l: usize, m: usize| l * (l + 1) / 2 + m;
    let x = 1.0 - t;
    let reinsch = t < 0.5;
    let mut qmm = 1.0;
    for m in 0..n {
        if m > 0 {
            qmm *= ((2 * m - 1) as f64 / (2 * m) as f64).sqrt() * s;
        }
        q[tri(m, m)] = qmm;
        if m + 1 >= n {
            continue;
        }
        let q1 = ((2 * m + 1) as f64).sqrt() * (qmm - t * qmm);
        q[tri(m + 1, m)] = q1;
        let mf = (m * m) as f64;
        let (mut p2, mut p1) = (qmm, q1);
        let mut delta = q1 - qmm;
        for l in (m + 2)..n {
            let a = (2 * l - 1) as f64;
            let b = (((l - 1) * (l - 1) - m * m) as f64).sqrt();
            let c = ((l * l - m * m) as f64).sqrt();
            let p = if reinsch {
                let g = (mf / (l as f64 + c) + mf / ((l - 1) as f64 + b) - a * t) / c;
                delta = (b / c) * delta + g * p1;
                p1 + delta
            } else {
                (a * x * p1 - b * p2) / c
            };
            q[tri(l, m)] = p;
            p2 = p1;
            p1 = p;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::matrix::band1_block;
    use super::super::ShRotation;
    use super::*;
    use glam::DMat3;

    /// Ivanic & Ruedenberg's recursion, kept as an independent reference for low bands (see the
    /// module docs for why it is not the production algorithm).
    fn ivanic_ruedenberg(bands: usize, r: &[[f64; 3]; 3]) -> Vec<f64> {
        let mut data = vec![0.0; block_offset(bands)];
        data[0] = 1.0;
        let b1 = band1_block(r);
        data[1..10].copy_from_slice(&b1.concat());
        for l in 2..bands {
            let (head, tail) = data.split_at_mut(block_offset(l));
            let prev = &head[block_offset(l - 1)..];
            ivanic_ruedenberg_band(l, &b1, prev, &mut tail[..(2 * l + 1) * (2 * l + 1)]);
        }
        data
    }

    /// Band `l >= 2` from band 1 (`r`, 3×3, indices m+1) and band `l-1` (`prev`, row-major
    /// `(2l-1)²`) into `out` (`(2l+1)²`), by Ivanic & Ruedenberg (1996) eq. 8.1 with Tables 1-2 and
    /// the 1998 corrections (see the module docs for the `V`, `m < 0` case).
    fn ivanic_ruedenberg_band(l: usize, r: &[[f64; 3]; 3], prev: &[f64], out: &mut [f64]) {
        let li = l as i64;
        let pw = 2 * l - 1;
        let w = 2 * l + 1;
        let rr = |i: i64, j: i64| r[(i + 1) as usize][(j + 1) as usize];
        let pv = |a: i64, b: i64| prev[(a + li - 1) as usize * pw + (b + li - 1) as usize];
        // Table 2, function P: column n of band l from band-1 column j = ±1 (edge columns) or 0.
        let p = |i: i64, a: i64, n: i64| -> f64 {
            if n == li {
                rr(i, 1) * pv(a, li - 1) - rr(i, -1) * pv(a, 1 - li)
            } else if n == -li {
                rr(i, 1) * pv(a, 1 - li) + rr(i, -1) * pv(a, li - 1)
            } else {
                rr(i, 0) * pv(a, n)
            }
        };
        let sqrt2 = std::f64::consts::SQRT_2;
        for m in -li..=li {
            let am = m.abs();
            let d0 = m == 0;
            for n in -li..=li {
                // Table 1 coefficients; each is a square root of a ratio of exact small integers.
                let denom = if n.abs() == li {
                    2 * li * (2 * li - 1)
                } else {
                    (li + n) * (li - n)
                } as f64;
                let mut val = 0.0;
                if am < li {
                    let u = (((li + m) * (li - m)) as f64 / denom).sqrt();
                    val += u * p(0, m, n);
                }
                // v: (1/2) √((1+δ_m0)(l+|m|-1)(l+|m|)/denom) (1 - 2δ_m0).
                let v = 0.5 * (((1 + d0 as i64) * (li + am - 1) * (li + am)) as f64 / denom).sqrt();
                let vv = if m == 0 {
                    -(p(1, 1, n) + p(-1, -1, n))
                } else if m == 1 {
                    sqrt2 * p(1, 0, n)
                } else if m == -1 {
                    sqrt2 * p(-1, 0, n)
                } else if m > 0 {
                    p(1, m - 1, n) - p(-1, 1 - m, n)
                } else {
                    p(1, m + 1, n) + p(-1, -m - 1, n)
                };
                val += v * vv;
                if !d0 && am + 1 < li {
                    // w: -(1/2) √((l-|m|-1)(l-|m|)/denom), zero for m = 0 and |m| >= l-1.
                    let wc = -0.5 * (((li - am - 1) * (li - am)) as f64 / denom).sqrt();
                    let ww = if m > 0 {
                        p(1, m + 1, n) + p(-1, -m - 1, n)
                    } else {
                        p(1, m - 1, n) - p(-1, 1 - m, n)
                    };
                    val += wc * ww;
                }
                out[(m + li) as usize * w + (n + li) as usize] = val;
            }
        }
    }

    /// Two independent algorithms agree for l <= 20, where Ivanic-Ruedenberg is still accurate
    /// (its error is ~2e-15 there): within 1e-14 per entry, for random-ish rotations and one
    /// near each gimbal point.
    #[test]
    fn matches_ivanic_ruedenberg_at_low_bands() {
        let axes = [
            [0.3, -0.8, 0.5],
            [1.0, 2.0, -0.5],
            [0.0, 1.0, 0.01],
            [1.0, 1.0, 1.0],
        ];
        let angles = [0.7, 2.9, 1e-7, std::f64::consts::PI - 1e-7];
        for (axis, angle) in axes.iter().zip(angles) {
            let m = DMat3::from_axis_angle(glam::DVec3::from_array(*axis).normalize(), angle);
            let rot = ShRotation::from_mat3(21, &m).unwrap();
            let reference = ivanic_ruedenberg(21, &rot.matrix());
            let e = rot
                .data
                .iter()
                .zip(&reference)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            assert!(e <= 1e-14, "axis {axis:?} angle {angle}: {e:e}");
        }
    }

    /// `legendre_q_table` against two independent references, |Q| <= 1 so absolute errors:
    /// - the crate's basis evaluator (another recurrence): `Q_l^0 = √(4π/(2l+1)) y_l0`,
    ///   `Q_l^m = (-1)^m √(4π/(2l+1)) y_lm / √2` at azimuth 0, within 1e-14, l < 120, for
    ///   β in [0.2, π/2] (closer to the pole the evaluator's own input conditioning, ~l² ulps
    ///   of cos β, exceeds that);
    /// - near the pole (β = 1e-8, 1e-3), the hypergeometric series
    ///   `Q_l^m = √((l+m)!/(l-m)!) / (2^m m!) sin^m β ₂F₁(m-l, l+m+1; m+1; sin²(β/2))`, whose
    ///   terms shrink by ~l² sin²(β/2) <= 4e-3: no cancellation. Within 2e-15 (~10 ulps; the
    ///   evaluator is off by 5e-15 already at l = 16 there), m <= 3.
    #[test]
    fn legendre_table_matches_references() {
        let n = 120;
        let ev = crate::sh::Evaluator64::new(n).unwrap();
        let mut y = vec![0.0; n * n];
        let mut q = vec![0.0; n * (n + 1) / 2];
        let table = |beta: f64, q: &mut [f64]| {
            let t = 2.0 * (beta / 2.0).sin().powi(2);
            legendre_q_table(n, beta.sin(), t, q);
        };
        for beta in [0.2, 0.9, 1.2, std::f64::consts::FRAC_PI_2] {
            table(beta, &mut q);
            ev.eval([beta.sin(), 0.0, beta.cos()], &mut y).unwrap();
            for l in 0..n {
                let k = (4.0 * std::f64::consts::PI / (2 * l + 1) as f64).sqrt();
                for m in 0..=l {
                    let sign = if m % 2 == 0 { 1.0 } else { -1.0 };
                    let expect = if m == 0 {
                        k * y[l * (l + 1)]
                    } else {
                        sign * k * y[l * (l + 1) + m] * std::f64::consts::FRAC_1_SQRT_2
                    };
                    let got = q[l * (l + 1) / 2 + m];
                    assert!(
                        (got - expect).abs() <= 1e-14,
                        "beta {beta} l {l} m {m}: {got} vs {expect}"
                    );
                }
            }
        }
        let mut worst: f64 = 0.0;
        for beta in [1e-8, 1e-3] {
            table(beta, &mut q);
            let z = (beta / 2.0).sin().powi(2);
            for l in 0..n {
                for m in 0..=l.min(3) {
                    let (lf, mf) = (l as f64, m as f64);
                    let mut pref = beta.sin().powi(m as i32);
                    for j in 0..m {
                        pref *= ((lf + mf - j as f64) * (lf - mf + 1.0 + j as f64)).sqrt()
                            / (2.0 * (j + 1) as f64);
                    }
                    let (mut term, mut sum) = (1.0, 1.0);
                    for k in 0..(l - m) {
                        let kf = k as f64;
                        term *= (mf - lf + kf) * (lf + mf + 1.0 + kf)
                            / ((mf + 1.0 + kf) * (kf + 1.0))
                            * z;
                        sum += term;
                    }
                    let (got, expect) = (q[l * (l + 1) / 2 + m], pref * sum);
                    worst = worst.max((got - expect).abs());
                    assert!(
                        (got - expect).abs() <= 2e-15,
                        "beta {beta} l {l} m {m}: {got} vs {expect}"
                    );
                }
            }
        }
        eprintln!("Legendre table near the pole: max error {worst:.2e}");
    }
}
