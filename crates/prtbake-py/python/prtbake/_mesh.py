"""Meshes given as numpy arrays, written as the USD text layer the bake reads (``Mesh`` prims
with ``points``, ``faceVertexCounts``/``faceVertexIndices``, ``normals`` and
``primvars:displayColor``), after checking every array and naming the bad one."""

from __future__ import annotations

from typing import Optional, Sequence

import numpy as np


def _floats(name: str, a, shape_text: str, cols: int) -> np.ndarray:
    arr = np.asarray(a)
    if arr.dtype.kind != "f":
        raise TypeError(f"{name}: expected a float array of shape {shape_text}, got dtype {arr.dtype}")
    if arr.ndim != 2 or arr.shape[1] != cols:
        raise ValueError(f"{name}: expected shape {shape_text}, got {arr.shape}")
    bad = np.flatnonzero(~np.isfinite(arr).all(axis=1))
    if bad.size:
        raise ValueError(f"{name}: row {bad[0]} {arr[bad[0]].tolist()} is not finite")
    return arr


class Mesh:
    """A triangle (or polygon) mesh from arrays, for :func:`prtbake.bake`.

    * ``points`` ``(N, 3)`` float32/float64, finite (stored as float32, as USD points are);
    * ``faces`` ``(F, k)`` integer vertex indices, ``k >= 3`` (polygons are triangulated as the
      bake triangulates USD faces: a fan);
    * ``normals`` ``(N, 3)`` per-vertex normals, optional (else the bake's area-weighted ones);
    * ``albedo`` in [0, 1], optional (else the bake's default 0.8 grey, or ``albedo=`` of
      :func:`bake`): ``(3,)`` for the whole mesh, ``(N, 3)`` per vertex or ``(F, 3)`` per face
      (USD ``vertex`` and ``uniform`` displayColor); ``albedo_interpolation`` (``"vertex"`` or
      ``"uniform"``) says which where ``N == F``;
    * ``name`` the prim's name under ``/World``.
    """

    def __init__(self, points, faces, normals=None, albedo=None, name: str = "mesh",
                 albedo_interpolation: Optional[str] = None):
        self.points = _floats("points", points, "(N, 3)", 3)
        f = np.asarray(faces)
        if f.dtype.kind not in "iu":
            raise TypeError(f"faces: expected an integer array of shape (F, k), got dtype {f.dtype}")
        if f.ndim != 2 or f.shape[1] < 3:
            raise ValueError(f"faces: expected shape (F, k) with k >= 3, got {f.shape}")
        n = self.points.shape[0]
        if f.size and (f.min() < 0 or f.max() >= n):
            bad = int(np.flatnonzero(((f < 0) | (f >= n)).any(axis=1))[0])
            raise ValueError(f"faces: row {bad} {f[bad].tolist()} indexes outside the {n} points")
        self.faces = f
        self.normals = None if normals is None else _floats("normals", normals, "(N, 3)", 3)
        if self.normals is not None and self.normals.shape[0] != n:
            raise ValueError(f"normals: {self.normals.shape[0]} rows for {n} points")
        self.albedo = None
        self.albedo_interpolation = "vertex"
        if albedo_interpolation not in (None, "vertex", "uniform"):
            raise ValueError(f"albedo_interpolation: {albedo_interpolation!r} is not 'vertex' or 'uniform'")
        if albedo is not None:
            a = np.asarray(albedo, dtype=np.float64)
            nf = f.shape[0]
            if a.shape == (3,):
                a = np.broadcast_to(a, (n, 3))
                albedo_interpolation = "vertex"
            a = _floats("albedo", a, "(3,), (N, 3) or (F, 3)", 3)
            if albedo_interpolation is None:
                if n == nf:
                    raise ValueError(f"albedo: {n} rows fit both the points and the faces: "
                                     "give albedo_interpolation='vertex' or 'uniform'")
                albedo_interpolation = "uniform" if a.shape[0] == nf else "vertex"
            want = nf if albedo_interpolation == "uniform" else n
            if a.shape[0] != want:
                raise ValueError(f"albedo: {a.shape[0]} rows for {n} points and {nf} faces "
                                 f"({albedo_interpolation})")
            if (a < 0).any() or (a > 1).any():
                raise ValueError("albedo: values outside [0, 1]")
            self.albedo = a
            self.albedo_interpolation = albedo_interpolation
        if not str(name).isidentifier():
            raise ValueError(f"name: {name!r} is not a USD prim name")
        self.name = str(name)


def _vec3(a: np.ndarray) -> str:
    # %.9g round-trips float32.
    return ", ".join("(%.9g, %.9g, %.9g)" % tuple(r) for r in a.astype(np.float32).tolist())


def to_usda(meshes: Sequence[Mesh], up_axis: str = "Y") -> str:
    """The USD text layer of ``meshes`` under ``/World``."""
    names = [m.name for m in meshes]
    if len(set(names)) != len(names):
        raise ValueError(f"asset: mesh names {names} are not distinct")
    out = ["#usda 1.0", "(", '    defaultPrim = "World"', f'    upAxis = "{up_axis}"', ")", "",
           'def Xform "World"', "{"]
    for m in meshes:
        f = m.faces
        out += [f'    def Mesh "{m.name}"', "    {",
                f"        int[] faceVertexCounts = [{', '.join([str(f.shape[1])] * f.shape[0])}]",
                f"        int[] faceVertexIndices = [{', '.join(map(str, f.reshape(-1).tolist()))}]",
                f"        point3f[] points = [{_vec3(m.points)}]",
                '        uniform token subdivisionScheme = "none"']
        if m.normals is not None:
            out += [f"        normal3f[] normals = [{_vec3(m.normals)}] (", '            interpolation = "vertex"',
                    "        )"]
        if m.albedo is not None:
            out += [f"        color3f[] primvars:displayColor = [{_vec3(m.albedo)}] (",
                    f'            interpolation = "{m.albedo_interpolation}"', "        )"]
        out += ["    }"]
    out += ["}", ""]
    return "\n".join(out)


def from_mapping(d) -> Mesh:
    """A :class:`Mesh` from a dict with the same keys."""
    return Mesh(d["points"], d["faces"], d.get("normals"), d.get("albedo"), d.get("name", "mesh"),
                d.get("albedo_interpolation"))


def coerce(asset) -> Optional[list]:
    """``asset`` as a list of meshes if it is a Mesh, a dict of arrays, or a sequence of them;
    None for anything else."""
    if isinstance(asset, Mesh):
        return [asset]
    if isinstance(asset, dict) and "points" in asset:
        return [from_mapping(asset)]
    if isinstance(asset, (list, tuple)) and asset and all(isinstance(a, (Mesh, dict)) for a in asset):
        return [a if isinstance(a, Mesh) else from_mapping(a) for a in asset]
    return None
