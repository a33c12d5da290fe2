#!/usr/bin/env python3
"""Generate high-precision reference values of the real SH basis for crates/prt-core/tests/sh_eval.rs.

Convention (crates/prt-core/src/sh/mod.rs): real orthonormal SH with the Condon-Shortley phase,
    y_l0 = K_l0 P_l^0(z),  y_lm = sqrt2 K_lm P_l^m(z) cos(m phi),  y_l,-m = sqrt2 K_lm P_l^m(z) sin(m phi),
    K_lm = sqrt((2l+1)/(4 pi) (l-m)!/(l+m)!),  P_l^m including (-1)^m,
so y_1,-1 = -0.488603 y, y_1,0 = 0.488603 z, y_1,1 = -0.488603 x.

Independence from the Rust evaluator: everything here is mpmath at 60 digits; P_l^m comes from
the *unnormalised* recurrence (l-m) P_l^m = (2l-1) z P_{l-1}^m - (l+m-1) P_{l-2}^m with
P_m^m = (-1)^m (2m-1)!! sin^m(theta), normalised with exact factorials, and phi from atan2 -- not
the normalised Cartesian recurrence of eval.rs. Every block is cross-checked against mpmath's
own legenp (hypergeometric, which carries the Condon-Shortley phase: legenp(1,1,0.5) = -0.866)
at sampled (l, m), and the high-band points against legenp wherever it converges.

Each direction is an f64 triple printed with repr (exactly representable); the reference is the
basis at its exact normalisation. Values are written with repr(float(v)): the correctly rounded
f64, at most 17 significant digits.

Usage (a venv with mpmath):
    python3 -m venv .venv-ref && .venv-ref/bin/pip install mpmath
    .venv-ref/bin/python tools/gen_sh_reference.py > tests/fixtures/sh/sh_reference.txt

File format (whitespace separated, '#' comments):
    block X Y Z LMAX            followed by LMAX+1 lines, line l holding y_l,-l .. y_l,l
    point X Y Z L M VALUE       a single value (M may be negative)
"""
import math
import random
import sys

import mpmath as mp

mp.mp.dps = 60


def unit(v):
    n = math.sqrt(sum(c * c for c in v))
    return tuple(c / n for c in v)


def frame(d):
    """Exact (in mp) normalisation of the f64 triple: cos theta, sin theta, phi."""
    x, y, z = (mp.mpf(c) for c in d)
    r = mp.sqrt(x * x + y * y + z * z)
    ct = z / r
    st = mp.sqrt(x * x + y * y) / r
    phi = mp.atan2(y, x)
    return ct, st, phi


def k_lm(l, m):
    return mp.sqrt((2 * l + 1) / (4 * mp.pi) * mp.factorial(l - m) / mp.factorial(l + m))


def assoc_column(m, lmax, ct, st):
    """Unnormalised P_l^m(ct), l = m..lmax, Condon-Shortley phase included."""
    pmm = (-1) ** m * mp.fac2(2 * m - 1) * st**m if m > 0 else mp.mpf(1)
    out = [pmm]
    if lmax > m:
        out.append((2 * m + 1) * ct * pmm)
    for l in range(m + 2, lmax + 1):
        out.append(((2 * l - 1) * ct * out[-1] - (l + m - 1) * out[-2]) / (l - m))
    return out


def real_sh(l, m, plm, phi):
    am = abs(m)
    v = k_lm(l, am) * plm
    if m == 0:
        return v
    return mp.sqrt(2) * v * (mp.cos(am * phi) if m > 0 else mp.sin(am * phi))


def block(d, lmax, rng):
    ct, st, phi = frame(d)
    vals = [[None] * (2 * l + 1) for l in range(lmax + 1)]
    for m in range(lmax + 1):
        col = assoc_column(m, lmax, ct, st)
        for l in range(m, lmax + 1):
            vals[l][l + m] = real_sh(l, m, col[l - m], phi)
            if m > 0:
                vals[l][l - m] = real_sh(l, -m, col[l - m], phi)
    # Cross-check against mpmath's hypergeometric legenp at sampled (l, m).
    checked = 0
    while checked < 40:
        l = rng.randint(0, lmax)
        m = rng.randint(-l, l)
        try:
            ref = real_sh(l, m, mp.legenp(l, abs(m), ct, type=2), phi)
        except ValueError:
            # legenp gives up on values far below its working precision (high m at 1e-6 rad
            # from the pole); draw another sample.
            continue
        checked += 1
        scale = mp.sqrt((2 * l + 1) / (4 * mp.pi))
        assert abs(ref - vals[l][l + m]) <= mp.mpf(10) ** -40 * scale, (d, l, m)
    return vals


def point(d, l, m):
    """y_lm by the unnormalised recurrence, checked against legenp where legenp converges."""
    ct, st, phi = frame(d)
    v = real_sh(l, m, assoc_column(abs(m), l, ct, st)[-1], phi)
    try:
        ref = real_sh(l, m, mp.legenp(l, abs(m), ct, type=2), phi)
        assert abs(ref - v) <= mp.mpf(10) ** -30 * abs(ref), (d, l, m)
    except ValueError:
        pass  # legenp does not converge deep in the evanescent region (m = 1200 at l = 2000)
    return v


def main():
    rng = random.Random(20261213)
    w = sys.stdout.write
    w("# Real orthonormal SH with Condon-Shortley phase, index l(l+1)+m; see tools/gen_sh_reference.py.\n")
    w(f"# mpmath {mp.__version__}, {mp.mp.dps} digits. Do not edit by hand.\n")
    # Sanity of the phase convention against the contract (y_1,-1 = -c y, y_1,1 = -c x).
    c1 = mp.sqrt(3 / (4 * mp.pi))
    d = unit((0.3, -0.5, 0.8))
    b = block(d, 1, rng)
    assert abs(b[1][0] + c1 * mp.mpf(d[1]) / mp.sqrt(sum(mp.mpf(c) ** 2 for c in d))) < 1e-40
    assert abs(b[1][2] + c1 * mp.mpf(d[0]) / mp.sqrt(sum(mp.mpf(c) ** 2 for c in d))) < 1e-40

    blocks = [
        (unit((0.48, -0.6, 0.64)), 200),  # generic
        (unit((0.05, -0.0711, 0.996)), 150),  # rho = 0.087, the worst case of the Unsold study
        (unit((-0.3, 0.2, -0.93)), 60),  # southern hemisphere
        (unit((0.8, 0.6, 1e-3)), 60),  # near the equator
        # 1e-6 rad from the north pole, phi = 0.3
        ((math.sin(1e-6) * math.cos(0.3), math.sin(1e-6) * math.sin(0.3), math.cos(1e-6)), 60),
    ]
    for d, lmax in blocks:
        vals = block(d, lmax, rng)
        w(f"block {d[0]!r} {d[1]!r} {d[2]!r} {lmax}\n")
        for row in vals:
            w(" ".join(repr(float(v)) for v in row) + "\n")

    # High bands: sin(theta) = 0.37, where at l = 2000 the columns m ~ 700-740 start near 1e-319
    # (sectoral rescaling) and m = 1000 lies deep in the evanescent region.
    st = 0.37
    d = (st * math.cos(1.1), st * math.sin(1.1), math.sqrt(1 - st * st))
    ms = list(range(680, 751, 5)) + [0, 1, 2, 100, 500, 1000, 1200]
    for m in ms:
        for sgn in (1, -1) if m else (1,):
            w(f"point {d[0]!r} {d[1]!r} {d[2]!r} 2000 {sgn * m} {float(point(d, 2000, sgn * m))!r}\n")
    d = unit((0.6, 0.3, -0.74))
    for m in (0, 3, 200, 400, 600, 999, 1000):
        w(f"point {d[0]!r} {d[1]!r} {d[2]!r} 1000 {m} {float(point(d, 1000, m))!r}\n")


if __name__ == "__main__":
    main()
