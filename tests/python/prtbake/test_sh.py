"""prtbake.sh against closed forms and identities of the real orthonormal SH basis."""
import numpy as np
import pytest

import prtbake
from prtbake import sh

RNG = np.random.default_rng(7)


def unit(n):
    d = RNG.normal(size=(n, 3))
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def closed_form_3_bands(d):
    """The 9 basis functions, written out (Condon-Shortley phase, index l(l+1)+m, z polar)."""
    x, y, z = d.T
    c0, c1 = 0.5 / np.sqrt(np.pi), np.sqrt(3 / (4 * np.pi))
    c2, c20 = 0.5 * np.sqrt(15 / np.pi), 0.25 * np.sqrt(5 / np.pi)
    return np.stack([np.full_like(x, c0), -c1 * y, c1 * z, -c1 * x, c2 * x * y, -c2 * y * z,
                     c20 * (3 * z * z - 1), -c2 * x * z, 0.5 * c2 * (x * x - y * y)], axis=1)


def sphere_grid(bands):
    """Gauss-Legendre in cos θ times uniform φ: exact for products of two band-limited functions
    below `bands` bands (degree < 2 bands in each variable)."""
    n = bands + 1
    t, wt = np.polynomial.legendre.leggauss(n)
    phi = (np.arange(2 * n) + 0.5) * np.pi / n
    tt, pp = np.meshgrid(t, phi, indexing="ij")
    s = np.sqrt(1 - tt ** 2)
    d = np.stack([s * np.cos(pp), s * np.sin(pp), tt], axis=-1).reshape(-1, 3)
    w = (wt[:, None] * np.full(2 * n, np.pi / n)[None, :]).reshape(-1)
    return d, w


def test_eval_matches_closed_form_f64_and_f32():
    d = unit(1000)
    # f64: the same formulas in another order of operations, to a few ulps.
    np.testing.assert_allclose(sh.eval(d, 3), closed_form_3_bands(d), rtol=0, atol=1e-14)
    y32 = sh.eval(d.astype(np.float32), 3)
    assert y32.dtype == np.float32 and y32.shape == (1000, 9) and y32.flags.c_contiguous
    # f32: single-precision rounding of values below 1.1.
    np.testing.assert_allclose(y32, closed_form_3_bands(d), rtol=0, atol=2e-6)


def test_eval_normalises_and_rows_are_per_direction():
    d = unit(64)
    np.testing.assert_array_equal(sh.eval(d * 3.5, 5)[10], sh.eval(d[10:11] * 3.5, 5)[0])
    np.testing.assert_allclose(sh.eval(d * 3.5, 5), sh.eval(d, 5), rtol=0, atol=1e-14)


def test_project_is_orthonormal_projection_on_exact_grid():
    bands = 6
    d, w = sphere_grid(2 * bands)
    y = sh.eval(d, bands)
    # Projecting basis function i gives the unit vector e_i (orthonormality, exact quadrature).
    for i in (0, 5, 17, 35):
        np.testing.assert_allclose(sh.project(d, w, y[:, i], bands), np.eye(bands * bands)[i], atol=1e-13)
    rgb = sh.project(d, w, y[:, [1, 2, 3]], bands)
    assert rgb.shape == (36, 3)
    np.testing.assert_allclose(rgb[1:4], np.eye(3), atol=1e-13)


def test_reconstruct_is_basis_dot_coefficients():
    d = unit(500)
    c = RNG.normal(size=25)
    np.testing.assert_allclose(sh.reconstruct(c, d), sh.eval(d, 5) @ c, rtol=1e-12, atol=1e-12)
    crgb = RNG.normal(size=(25, 3))
    np.testing.assert_allclose(sh.reconstruct(crgb, d), sh.eval(d, 5) @ crgb, rtol=1e-12, atol=1e-12)


def random_rotation():
    q, r = np.linalg.qr(RNG.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    return q if np.linalg.det(q) > 0 else -q


@pytest.mark.parametrize("bands", [1, 3, 8])
def test_rotate_turns_the_function(bands):
    r = random_rotation()
    d = unit(300)
    c = RNG.normal(size=(bands * bands, 3))
    rc = sh.rotate(c, r)
    # g(R d) = f(d); the rotation is exact up to rounding of the Wigner recurrences.
    np.testing.assert_allclose(sh.reconstruct(rc, d @ r.T), sh.reconstruct(c, d), atol=1e-11)
    # A rotation is orthogonal on every band: per-band energy is kept.
    np.testing.assert_allclose(sh.band_energy(rc), sh.band_energy(c), rtol=1e-12)


def test_rotate_refuses_a_non_rotation():
    with pytest.raises(ValueError):
        sh.rotate(np.zeros(9), np.diag([1.0, 1.0, -1.0]))


def test_irradiance_of_constant_and_clamped_cosine_kernel():
    # Constant radiance 1 (c_0 = 2√π): E = π for every normal.
    c = np.zeros(9)
    c[0] = 2 * np.sqrt(np.pi)
    np.testing.assert_allclose(sh.reconstruct(sh.irradiance(c), unit(50)), np.pi, rtol=1e-14)
    # ZH of max(cos θ, 0): √π/2, √(π/3), √(5π)/8 (Ramamoorthi-Hanrahan).
    np.testing.assert_allclose(sh.clamped_cosine(3), [np.sqrt(np.pi) / 2, np.sqrt(np.pi / 3),
                                                      np.sqrt(5 * np.pi) / 8], rtol=1e-14)
    rad = RNG.normal(size=(16, 3))
    np.testing.assert_allclose(sh.convolve(rad, sh.clamped_cosine(4)), sh.irradiance(rad), rtol=1e-14)


def test_windows_and_band_energy():
    l = np.arange(6)
    np.testing.assert_allclose(sh.window_factors("hann", 4.0, 6),
                               np.where(l < 4, (1 + np.cos(np.pi * l / 4)) / 2, 0), atol=1e-15)
    np.testing.assert_allclose(sh.window_factors("gaussian", 3.0, 6), np.exp(-l * (l + 1) / 9), rtol=1e-14)
    c = RNG.normal(size=36)
    w = sh.window(c, "lanczos", 5.0)
    f = sh.window_factors("lanczos", 5.0, 6)
    band = np.repeat(l, 2 * l + 1)
    np.testing.assert_allclose(w, c * f[band], rtol=1e-14)
    np.testing.assert_allclose(sh.band_energy(c), np.bincount(band, c * c), rtol=1e-13)


def test_dering_makes_a_truncated_delta_non_negative():
    # A delta at +z truncated to 8 bands rings negative; deringing removes that.
    c = sh.eval(np.array([[0.0, 0.0, 1.0]]), 8)[0]
    d = unit(20000)
    assert sh.reconstruct(c, d).min() < -0.05
    out, width = sh.dering(c)
    assert width is not None and width > 0
    # Non-negative at the searched minimum; sampled directions may sit a hair below by rounding.
    assert sh.reconstruct(out, d).min() > -1e-9


def test_bad_arguments_name_the_argument():
    with pytest.raises(TypeError, match="dirs"):
        sh.eval(np.zeros((4, 3), dtype=np.int64), 3)
    with pytest.raises(ValueError, match="dirs"):
        sh.eval(np.zeros((4, 2)), 3)
    with pytest.raises(ValueError, match="#1"):
        sh.eval(np.array([[0, 0, 1.0], [0, 0, 0]]), 3)
    with pytest.raises(ValueError, match="#0"):
        sh.eval(np.array([[np.nan, 0, 1.0]]), 3)
    with pytest.raises(ValueError, match="coeffs"):
        sh.reconstruct(np.zeros(8), unit(3))
    with pytest.raises(ValueError, match="coeffs"):
        sh.reconstruct(np.zeros((9, 2)), unit(3))
    with pytest.raises(TypeError, match="matrix"):
        sh.rotate(np.zeros(9), np.array([["a"] * 3] * 3))
    with pytest.raises(ValueError, match="weights"):
        sh.project(unit(4), np.ones(3), np.ones(4), 2)
    with pytest.raises(ValueError, match="window"):
        sh.window(np.zeros(4), "box", 1.0)


def test_eval_reads_c_contiguous_input_in_place_and_other_layouts_too():
    d = np.asfortranarray(unit(100))
    np.testing.assert_array_equal(sh.eval(d, 4), sh.eval(np.ascontiguousarray(d), 4))
    assert prtbake.sh.eval(d[::2], 2).shape == (50, 4)
