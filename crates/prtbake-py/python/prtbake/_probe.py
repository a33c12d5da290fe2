"""``prtbake.Probe``: a light probe as the CLI reads one, and its SH."""

from __future__ import annotations

import os
from typing import Optional, Union

import numpy as np

from . import _prtbake, sh

PathLike = Union[str, "os.PathLike[str]"]

#: Layouts (``--layout``) and lat-long conventions (``--convention``), docs/probes.md.
LAYOUTS = ("latlong", "cube", "cross", "angular", "mirrorball")
CONVENTIONS = ("openexr", "renderman", "blender")
BAD_PIXELS = ("reject", "zero", "clamp")


def _flags(layout: str, convention: str, bad_pixels: str) -> list:
    return ["--layout", str(layout), "--convention", str(convention), "--bad-pixels", str(bad_pixels)]


class Probe:
    """A light probe: an environment image in one of the CLI's layouts, read and sanitised as
    ``prtbake project`` and ``prtbake bake`` read it (``Probe.load``), or given as an array
    (``Probe.from_image``).

    ``sh(bands)`` is its projection, ``(bands², 3)`` float64 RGB in the CLI's basis and frame
    (asset space, z the polar axis; :mod:`prtbake.sh`), equal to ``prtbake project``'s output.
    ``rotated(R)`` is the probe turned by the rotation ``R`` (applied to its SH).
    """

    def __init__(self, image: "_prtbake.ProbeImage", flags: list,
                 rotation: Optional[np.ndarray] = None, path: Optional[str] = None):
        self._image = image
        self._flags = list(flags)
        self._rotation = rotation
        self._path = path

    @classmethod
    def load(cls, path: PathLike, layout: str = "latlong", convention: str = "openexr",
             bad_pixels: str = "reject") -> "Probe":
        """Reads the probe at ``path`` (EXR, Radiance HDR, PFM, and with the ``oiio`` build every
        format OpenImageIO reads; a cube map as six files with ``{face}`` in the path). A missing
        file is a ``prtbake.MissingFileError`` (a ``FileNotFoundError``), an unreadable one an
        ``InputError``, NaN texels under ``bad_pixels="reject"`` a ``DataError``."""
        p = os.fspath(path)
        flags = _flags(layout, convention, bad_pixels)
        return cls(_prtbake.probe_load(p, flags), flags, path=p)

    @classmethod
    def from_image(cls, image, layout: str = "latlong", convention: str = "openexr",
                   bad_pixels: str = "reject") -> "Probe":
        """A probe from a linear RGB ``(height, width, 3)`` float array (row 0 on top), in
        ``layout`` (a single-image layout: latlong, cross, angular, mirrorball, or a cube strip).
        """
        arr = np.asarray(image)
        if arr.dtype.kind != "f":
            raise TypeError(f"image: expected a float array of shape (height, width, 3), got dtype {arr.dtype}")
        if arr.ndim != 3 or arr.shape[2] != 3:
            raise ValueError(f"image: expected shape (height, width, 3), got {arr.shape}")
        flags = _flags(layout, convention, bad_pixels)
        img = np.ascontiguousarray(arr, dtype=np.float32)
        return cls(_prtbake.probe_from_image(img, flags), flags)

    def sh(self, bands: int) -> np.ndarray:
        """The projection onto ``bands`` bands, ``(bands², 3)`` float64."""
        c = self._image.sh(int(bands))
        return c if self._rotation is None else sh.rotate(c, self._rotation)

    def band_truncation(self, bands: int) -> float:
        """Relative L2 irradiance error of truncating the probe to ``bands`` bands (from a
        17-band projection; the figure ``bands="auto"`` chooses by). Rotation-invariant."""
        return self._image.band_truncation(int(bands))

    def rotated(self, matrix) -> "Probe":
        """This probe turned by the 3x3 rotation ``matrix`` (``L'(R d) = L(d)``), composed with
        any earlier rotation; :func:`prtbake.bake` bakes it turned."""
        m = np.asarray(matrix, dtype=np.float64)
        if m.shape != (3, 3):
            raise ValueError(f"matrix: expected shape (3, 3), got {m.shape}")
        r = m if self._rotation is None else m @ self._rotation
        return Probe(self._image, self._flags, r, None)

    @property
    def image(self) -> np.ndarray:
        """The sanitised image, ``(height, width, 3)`` float32 (a copy)."""
        return self._image.image()

    @property
    def file(self) -> str:
        """The file read, or ``<array>`` for an image given as an array (rotated or not)."""
        return self._image.file

    @property
    def path(self) -> Optional[str]:
        """The file read, or None (an array, or a rotated probe)."""
        return self._path

    @property
    def bad_pixels_changed(self) -> dict:
        """Texel channels the bad-pixel policy set: ``{"non_finite": k, "negative": k}``."""
        nf, neg = self._image.pixel_report()
        return {"non_finite": nf, "negative": neg}

    def __repr__(self) -> str:
        src = self._path or "<array>"
        return f"Probe({src!r}, {' '.join(self._flags)}{', rotated' if self._rotation is not None else ''})"
