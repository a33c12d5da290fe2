"""``prtbake.bake``: the CLI's bake from Python, and its result."""

from __future__ import annotations

import json
import os
import tempfile
from typing import Any, Callable, Dict, List, Optional, Union

import numpy as np

from . import _mesh, _prtbake
from ._errors import UsageError
from ._probe import Probe

#: Settings that are not bake settings in Python: the outputs are ``BakeResult.write``'s.
_NOT_SETTINGS = {"output": "pass the path to BakeResult.write", "o": "pass the path to BakeResult.write",
                 "report": "pass report= to BakeResult.write", "probe_args": "use layout=, convention=, bad_pixels="}


def _flag(key: str, value: Any) -> List[str]:
    """The CLI flags of one setting (module docs of ``bake``)."""
    if key in _NOT_SETTINGS:
        raise UsageError(f"{key}: not a bake setting ({_NOT_SETTINGS[key]})")
    flag = "--" + key.replace("_", "-")
    if value is None or value is False:
        return []
    if value is True:
        return [flag]
    if key == "texture_size" and isinstance(value, (tuple, list)):
        return [flag, "x".join(str(int(v)) for v in value)]
    if isinstance(value, (tuple, list, np.ndarray)):
        return [flag, ",".join(repr(float(v)) if isinstance(v, float) else str(v) for v in value)]
    if isinstance(value, float):
        return [flag, repr(value)]
    return [flag, os.fspath(value) if isinstance(value, os.PathLike) else str(value)]


def _is_stage(asset) -> bool:
    return hasattr(asset, "GetRootLayer") and hasattr(asset, "ExportToString")


class _Scratch:
    """A temporary folder for an in-memory asset's layer, kept as long as the result."""

    def __init__(self):
        self._dir = tempfile.TemporaryDirectory(prefix="prtbake-")
        self.path = self._dir.name

    def write(self, name: str, text: str) -> str:
        p = os.path.join(self.path, name)
        with open(p, "w", encoding="utf-8") as f:
            f.write(text)
        return p


def _asset_path(asset, settings: dict):
    """The asset's file, and the scratch folder that holds it when it was given in memory."""
    meshes = _mesh.coerce(asset)
    if meshes is not None or _is_stage(asset):
        scratch = _Scratch()
        if meshes is not None:
            text = _mesh.to_usda(meshes)
        else:
            # The composed stage, flattened into one layer (sublayers, references, variants
            # resolved): what the stage shows is what is baked.
            text = asset.ExportToString()
        # The layer lives in a temporary folder: write a self-contained stage by default.
        settings.setdefault("flatten", True)
        return scratch.write("asset.usda", text), scratch
    if isinstance(asset, (str, os.PathLike)):
        return os.fspath(asset), None
    raise TypeError(f"asset: expected a path, a pxr.Usd.Stage or prtbake.Mesh arrays, got {type(asset).__name__}")


def _probe_flags(probe, layout, convention, bad_pixels):
    """The probe flags of the bake and, for a :class:`Probe`, its read image and rotation (the
    bake uses them instead of reading a file again)."""
    if probe is None:
        raise UsageError("probe: a bake needs a probe (a path or a prtbake.Probe)")
    if isinstance(probe, Probe):
        if layout or convention or bad_pixels:
            raise UsageError("probe: layout/convention/bad_pixels are the Probe's own; load it with them")
        return ["--probe", probe.file] + probe._flags, probe._image, probe._rotation
    flags = ["--probe", os.fspath(probe)]
    for k, v in (("layout", layout), ("convention", convention), ("bad_pixels", bad_pixels)):
        flags += _flag(k, v)
    return flags, None, None


class PrimResult:
    """One prim's baked data as the USD output writes it (float32, USD element order).

    * ``path``: the prim path; ``interpolation``: ``"vertex"`` or ``"faceVarying"``;
    * ``transfer``: ``(elements, channels, n²)`` (channels 1 grey or 3 RGB). The USD primvar
      ``primvars:prt:transfer`` is ``transfer[:, 0, :]`` flattened (grey, ``float[]``) or
      ``transfer.transpose(0, 2, 1)`` as ``float3[]`` (RGB: one triple per coefficient);
    * ``transfer_matrix``: ``(elements, channels, n², n²)`` row-major glossy matrices or None
      (``primvars:prt:transferMatrix``, likewise);
    * ``transfer_error``: ``(elements,)`` or None (``primvars:prt:transferError``);
    * ``texels``: for a texture bake, ``{"names", "planes" (planes, height, width), and
      "glossy_names", "glossy_planes" with glossy}``: the EXR channels; else None.
    """

    def __init__(self, d: dict):
        self.path: str = d["path"]
        self.interpolation: str = d["interpolation"]
        self.transfer: np.ndarray = d["transfer"]
        self.transfer_matrix: Optional[np.ndarray] = d["transfer_matrix"]
        self.transfer_error: Optional[np.ndarray] = d["transfer_error"]
        self.texels: Optional[dict] = d["texels"]

    def __repr__(self) -> str:
        return f"PrimResult({self.path!r}, {self.interpolation}, transfer {self.transfer.shape})"


class BakeResult:
    """The result of :func:`bake`. Arrays are C-contiguous numpy arrays made by the Rust code.

    * ``prims``: ``{prim path: PrimResult}``, what the USD output holds per prim;
    * ``points``: per bake point (float64): ``vertex`` ``(P,)`` uint32 (the merged vertex),
      ``transfer``/``noise``/``bias`` ``(P, channels, n²)``, ``glossy`` ``(P, g, n², n²)`` or
      None, ``transfer_error`` ``(P,)``, ``exit_radiance``/``exit_radiance_error`` ``(P, 3)``
      under the probe, and ``corner_points`` ``(triangles, 3)``;
    * ``plan``, ``report``: the dicts of the CLI's ``plan`` and ``report`` log events;
    * ``probe_sh`` ``(n², 3)``, ``bands``, ``channels``, ``band_truncation``;
    * ``write(path, report=None)``: the outputs ``prtbake bake -o path`` writes, the same bytes.
    """

    def __init__(self, inner: "_prtbake.BakeResult", scratch: Optional[_Scratch]):
        self._inner = inner
        self._scratch = scratch
        self._prims: Optional[Dict[str, PrimResult]] = None
        self._points: Optional[dict] = None

    @property
    def bands(self) -> int:
        return self._inner.bands

    @property
    def channels(self) -> int:
        return self._inner.channels

    @property
    def band_truncation(self) -> float:
        return self._inner.band_truncation

    @property
    def plan(self) -> dict:
        return json.loads(self._inner.plan_json())

    @property
    def report(self) -> dict:
        return json.loads(self._inner.report_json())

    @property
    def probe_pixels(self) -> dict:
        return json.loads(self._inner.probe_pixels_json())

    @property
    def probe_sh(self) -> np.ndarray:
        return self._inner.probe_sh()

    @property
    def prims(self) -> Dict[str, PrimResult]:
        if self._prims is None:
            self._prims = {d["path"]: PrimResult(d) for d in self._inner.prim_arrays()}
        return self._prims

    @property
    def points(self) -> dict:
        if self._points is None:
            self._points = self._inner.point_arrays()
        return self._points

    def write(self, path: Union[str, "os.PathLike[str]"], report: Union[None, str, "os.PathLike[str]"] = None,
              log: Optional[Callable[[dict], Any]] = None) -> None:
        """Writes ``path`` (``.usda``, ``.usdc``/``.usd``, or ``.json``; with ``texture_size``,
        the EXR textures beside it) and the ``report`` JSON if given: the bytes ``prtbake bake``
        writes for the same settings and seed, atomically (temporary files renamed into place:
        an error or Ctrl-C leaves earlier files unchanged)."""
        self._inner.write(os.fspath(path), None if report is None else os.fspath(report), log)


def bake(asset, probe=None, *, progress: Optional[Callable[[str, int, int], Any]] = None,
         log: Optional[Callable[[dict], Any]] = None, threads: Optional[int] = None,
         layout: Optional[str] = None, convention: Optional[str] = None, bad_pixels: Optional[str] = None,
         **settings) -> BakeResult:
    """Bakes ``asset`` under ``probe`` as ``prtbake bake`` does and returns the result in memory.

    ``asset``: a path (USD, OBJ, OFF, PLY), a ``pxr.Usd.Stage`` (baked from its flattened text,
    ``stage.ExportToString()``, so unsaved edits count), or meshes as arrays (a
    :class:`prtbake.Mesh`, a dict with its keys, or a list of them). In-memory assets are written
    as a temporary layer and default to ``flatten=True`` (a self-contained output stage).

    ``probe``: a path (with ``layout``, ``convention``, ``bad_pixels`` as the CLI's flags) or a
    :class:`prtbake.Probe` (loaded, from an array, or rotated: baked as read, its SH turned by its
    rotation; the report names its file, ``<array>`` for an array).

    ``settings``: every flag of ``prtbake bake`` by its name with ``_`` for ``-``
    (``transfer="shadowed"``, ``bands=4`` or ``"auto"``, ``samples=256``, ``glossy=True``,
    ``texture_size=512`` or ``(w, h)``, ``tracer="obvhs"``, ``seed=7``, ``albedo=(r, g, b)``,
    ``target_error=``, ``bounces=``, ``prim=``, ``flatten=``, ``max_memory="4G"``, ...): ``True``
    gives a switch, ``None``/``False`` leaves it out, sequences are comma-joined. Settings are
    checked by the CLI's parser: an unknown name or bad value is a ``prtbake.UsageError``
    (a ``ValueError``) with the CLI's message.

    ``progress(phase, done, total)`` and ``log(record)`` are called in the calling thread while
    the bake runs with the GIL released; log lines also go to the ``prtbake`` logger.
    ``threads``: worker threads (default: every core, or ``RAYON_NUM_THREADS``); the result does
    not depend on it. Ctrl-C raises ``KeyboardInterrupt`` at the workers' next progress tick
    (nothing is written: files are written only by ``BakeResult.write``).
    """
    settings = dict(settings)
    path, scratch = _asset_path(asset, settings)
    flags, image, rotation = _probe_flags(probe, layout, convention, bad_pixels)
    argv = [path] + flags
    for k, v in settings.items():
        argv += _flag(k, v)
    inner = _prtbake.bake(argv, progress, log, threads, image, rotation)
    return BakeResult(inner, scratch)
