"""Spherical harmonics on numpy arrays, in prtbake's conventions (those of the Rust API,
``prt_core::sh``, and of every file the CLI writes):

* real orthonormal SH with the Condon-Shortley phase, ``∫ y_i y_j dω = δ_ij``;
* coefficient index ``i = l(l+1) + m`` for band ``l`` and ``-l <= m <= l``; ``n`` bands hold
  ``n²`` coefficients;
* z is the polar axis: ``y_1 = sqrt(3/4π) y``, ``y_2 = sqrt(3/4π) z``, ``y_3 = sqrt(3/4π) x``;
* directions are ``(N, 3)`` arrays, normalised by the routines (zero or non-finite is a
  ``ValueError`` naming its row);
* coefficients are ``(n²,)`` (one channel) or ``(n², 3)`` (RGB, ``[coefficient][channel]``, as
  ``Probe.sh`` returns them), float64.

Every result is a new C-contiguous float64 array (``eval``: the dtype of ``dirs``), built by
the Rust code without a further copy; large batches run in parallel with the GIL released.
"""

from __future__ import annotations

import math
from typing import Optional, Tuple

import numpy as np

from . import _prtbake

__all__ = [
    "eval", "project", "reconstruct", "rotate", "convolve", "clamped_cosine", "irradiance",
    "window", "window_factors", "dering", "band_energy", "WINDOWS",
]

#: Window names of :func:`window` (``gaussian`` is the heat kernel ``exp(-l(l+1)/w²)``).
WINDOWS = ("identity", "hann", "lanczos", "sinc4", "gaussian")


def _float_array(name: str, a, ndims: Tuple[int, ...], shape_text: str) -> np.ndarray:
    """``a`` as a C-contiguous float64 array, or TypeError/ValueError naming ``name``."""
    arr = np.asarray(a)
    if arr.dtype.kind not in "fiu" or arr.dtype == np.float16:
        raise TypeError(f"{name}: expected a float array of shape {shape_text}, got dtype {arr.dtype}")
    if arr.ndim not in ndims:
        raise ValueError(f"{name}: expected shape {shape_text}, got {arr.shape}")
    return np.ascontiguousarray(arr, dtype=np.float64)


def _dirs(name: str, dirs) -> np.ndarray:
    d = _float_array(name, dirs, (2,), "(N, 3)")
    if d.shape[1] != 3:
        raise ValueError(f"{name}: expected shape (N, 3), got {d.shape}")
    return d


def _coeffs(name: str, c) -> np.ndarray:
    arr = _float_array(name, c, (1, 2), "(n²,) or (n², 3)")
    if arr.ndim == 2 and arr.shape[1] != 3:
        raise ValueError(f"{name}: expected shape (n²,) or (n², 3), got {arr.shape}")
    n = arr.shape[0]
    if n == 0 or math.isqrt(n) ** 2 != n:
        raise ValueError(f"{name}: {n} coefficients, not a square n² (n bands)")
    return arr


def eval(dirs, bands: int, out: Optional[np.ndarray] = None) -> np.ndarray:  # noqa: A001
    """The SH basis at every direction: ``(N, 3)`` float32 or float64 → ``(N, bands²)`` of the
    same dtype, row ``k`` holding ``y_i(dirs[k] / |dirs[k]|)`` for ``i = l(l+1)+m``.

    float32 and float64 C-contiguous input is read in place (no copy); other float layouts are
    made contiguous first. Any other dtype is a TypeError naming ``dirs``; ``bands`` from 1 up.
    ``out``: a C-contiguous ``(N, bands²)`` array of the same dtype to fill (and return) instead
    of a new one, e.g. one buffer reused over blocks of a large batch.
    """
    arr = np.asarray(dirs)
    if arr.dtype not in (np.float32, np.float64):
        raise TypeError(f"dirs: expected a float32 or float64 array of shape (N, 3), got dtype {arr.dtype}")
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"dirs: expected shape (N, 3), got {arr.shape}")
    return _prtbake.sh_eval(np.ascontiguousarray(arr), int(bands), out)


def project(dirs, weights, values, bands: int) -> np.ndarray:
    """Projection of weighted samples: ``c_i = Σ_k w_k f_k y_i(d_k)``.

    ``dirs`` ``(N, 3)``, ``weights`` ``(N,)`` (``4π/N`` for an equal-area set, quadrature
    weights, or ``1/(N pdf)`` for Monte Carlo), ``values`` ``(N,)`` or ``(N, 3)`` → ``(n²,)``
    or ``(n², 3)``.
    """
    d = _dirs("dirs", dirs)
    w = _float_array("weights", weights, (1,), "(N,)")
    v = _float_array("values", values, (1, 2), "(N,) or (N, 3)")
    for name, a in (("weights", w), ("values", v)):
        if a.shape[0] != d.shape[0]:
            raise ValueError(f"{name}: {a.shape[0]} rows for {d.shape[0]} directions")
    return _prtbake.sh_project(d, w, v, int(bands))


def reconstruct(coeffs, dirs) -> np.ndarray:
    """The expansion's value at every direction: ``(n²,)`` → ``(N,)``, ``(n², 3)`` → ``(N, 3)``."""
    return _prtbake.sh_reconstruct(_coeffs("coeffs", coeffs), _dirs("dirs", dirs))


def rotate(coeffs, matrix) -> np.ndarray:
    """The coefficients of the function rotated by the 3x3 rotation ``matrix`` (any band count):
    ``g(R d) = f(d)``, i.e. ``reconstruct(rotate(c, R), R @ d) == reconstruct(c, d)``. A matrix
    that is not a rotation (orthonormal, determinant +1) is a ValueError."""
    m = _float_array("matrix", matrix, (2,), "(3, 3)")
    if m.shape != (3, 3):
        raise ValueError(f"matrix: expected shape (3, 3), got {m.shape}")
    return _prtbake.sh_rotate(_coeffs("coeffs", coeffs), m)


def convolve(coeffs, kernel) -> np.ndarray:
    """Convolution with the zonal kernel ``kernel`` (its ZH coefficients ``h_l``, at least as many
    bands as ``coeffs``): ``(h ⋆ f)_lm = sqrt(4π/(2l+1)) h_l f_lm``."""
    k = _float_array("kernel", kernel, (1,), "(bands,)")
    return _prtbake.sh_convolve(_coeffs("coeffs", coeffs), list(k))


def clamped_cosine(bands: int) -> np.ndarray:
    """ZH coefficients ``(bands,)`` of the clamped cosine ``max(cos θ, 0)`` about +z (the
    irradiance kernel)."""
    return _prtbake.sh_clamped_cosine(int(bands))


def irradiance(radiance) -> np.ndarray:
    """Irradiance ``E(n) = ∫ L(ω) max(n·ω, 0) dω`` of a radiance expansion, as SH of the normal
    (Ramamoorthi-Hanrahan): the convolution with :func:`clamped_cosine`."""
    return _prtbake.sh_irradiance(_coeffs("radiance", radiance))


def window(coeffs, name: str, width: float = 0.0) -> np.ndarray:
    """The coefficients multiplied per band by the window ``name`` (one of :data:`WINDOWS`) of
    ``width`` in band units: ``hann`` ``(1+cos(πl/w))/2``, ``lanczos`` ``sinc(πl/w)``, ``sinc4``
    ``sinc(πl/w)⁴`` (0 from ``l >= w``), ``gaussian`` ``exp(-l(l+1)/w²)``."""
    return _prtbake.sh_window(_coeffs("coeffs", coeffs), str(name), float(width))


def window_factors(name: str, width: float, bands: int) -> np.ndarray:
    """The per-band factors ``(bands,)`` of :func:`window`."""
    return _prtbake.sh_window_factors(str(name), float(width), int(bands))


def dering(coeffs) -> Tuple[np.ndarray, Optional[float]]:
    """Automatic deringing: the narrowest-loss Gaussian window that makes the expansion
    non-negative everywhere (each channel for RGB, one window for all). Returns the windowed
    coefficients and the window's width (None when no window was needed)."""
    return _prtbake.sh_dering(_coeffs("coeffs", coeffs))


def band_energy(coeffs) -> np.ndarray:
    """Energy per band, ``Σ_m c_lm²``: ``(bands,)`` or ``(bands, 3)``."""
    return _prtbake.sh_band_energy(_coeffs("coeffs", coeffs))
