"""Independent references for the bake: scenes built here, written as USD for prtbake and handed to
Mitsuba 3 (a path tracer that shares no code with prtbake) as the same triangles, normals, albedo and
light probe.

Exit radiance at a vertex p with normal n is measured by a Mitsuba `radiancemeter` at p + eps n looking
along -n (path integrator, no Russian roulette: `rr_depth` above `max_depth`). Mitsuba's `envmap` uses
the OpenEXR lat-long convention (+y up, +z at the centre column, +x at s = 0.25), which is prtbake's
`--convention openexr`; `probe_direction` below is that mapping, and the harness test checks that
both programs agree on it. A probe band-limited to l <= 2 makes 3-band PRT exact, so every difference
between the bake and the path tracer is the bake's own error (noise, bounce discretisation), plus the
reference's noise, which each test keeps well below its tolerance.
"""
import json
import math
import os
import subprocess
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]


def prtbake():
    exe = os.environ.get("PRTBAKE") or str(ROOT / "target/release/prtbake")
    if not Path(exe).is_file():
        raise FileNotFoundError(f"prtbake binary {exe} not found: build it or set PRTBAKE")
    return exe


# --- geometry -------------------------------------------------------------------------------------

class Mesh:
    """Triangles with per-vertex normals and one RGB albedo."""

    def __init__(self, name, points, faces, normals, albedo):
        self.name = name
        self.points = np.asarray(points, dtype=np.float64)
        self.faces = np.asarray(faces, dtype=np.int64)
        self.normals = np.asarray(normals, dtype=np.float64)
        self.albedo = tuple(float(a) for a in albedo)


def icosphere(name, subdiv, center, radius, albedo):
    """Geodesic sphere (icosahedron, each triangle split in 4 `subdiv` times); smooth normals are the
    exact sphere normals at the vertices."""
    t = (1 + math.sqrt(5)) / 2
    v = [(-1, t, 0), (1, t, 0), (-1, -t, 0), (1, -t, 0), (0, -1, t), (0, 1, t), (0, -1, -t),
         (0, 1, -t), (t, 0, -1), (t, 0, 1), (-t, 0, -1), (-t, 0, 1)]
    v = [np.array(p, dtype=np.float64) / np.linalg.norm(p) for p in v]
    f = [(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4),
         (11, 10, 2), (10, 7, 6), (7, 1, 8), (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8), (3, 8, 9),
         (4, 9, 5), (2, 4, 11), (6, 2, 10), (8, 6, 7), (9, 8, 1)]
    for _ in range(subdiv):
        mid = {}

        def m(a, b):
            k = (min(a, b), max(a, b))
            if k not in mid:
                p = v[a] + v[b]
                v.append(p / np.linalg.norm(p))
                mid[k] = len(v) - 1
            return mid[k]

        f = [g for a, b, c in f for g in
             ((a, m(a, b), m(c, a)), (b, m(b, c), m(a, b)), (c, m(c, a), m(b, c)),
              (m(a, b), m(b, c), m(c, a)))]
    n = np.array(v)
    return Mesh(name, np.asarray(center) + radius * n, f, n, albedo)


def grid(name, size, cells, albedo, height=0.0):
    """A square of side `size` in the plane y = height, facing +y, of cells x cells quads split in
    2 triangles each (cells = 1: the 2-triangle floor)."""
    s = np.linspace(-size / 2, size / 2, cells + 1)
    pts = np.array([(x, height, z) for z in s for x in s])
    idx = lambda i, j: j * (cells + 1) + i
    faces = []
    for j in range(cells):
        for i in range(cells):
            a, b, c, d = idx(i, j), idx(i + 1, j), idx(i + 1, j + 1), idx(i, j + 1)
            # Counter-clockwise seen from +y.
            faces += [(a, d, c), (a, c, b)]
    return Mesh(name, pts, faces, np.tile((0.0, 1.0, 0.0), (len(pts), 1)), albedo)


def write_usda(path, meshes):
    """One stage, y up, a Mesh prim per mesh under /Root (in order: the bake's points follow the prims'
    order), with vertex normals and a constant displayColor (the bake's albedo)."""
    from pxr import Gf, Usd, UsdGeom, Vt

    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    root = UsdGeom.Xform.Define(stage, "/Root")
    stage.SetDefaultPrim(root.GetPrim())
    for m in meshes:
        g = UsdGeom.Mesh.Define(stage, f"/Root/{m.name}")
        g.CreatePointsAttr(Vt.Vec3fArray([Gf.Vec3f(*p) for p in m.points]))
        g.CreateFaceVertexCountsAttr([3] * len(m.faces))
        g.CreateFaceVertexIndicesAttr([int(i) for i in m.faces.ravel()])
        g.CreateSubdivisionSchemeAttr("none")
        g.CreateNormalsAttr(Vt.Vec3fArray([Gf.Vec3f(*n) for n in m.normals]))
        g.SetNormalsInterpolation("vertex")
        g.CreateDisplayColorAttr([Gf.Vec3f(*m.albedo)])
    stage.Save()


# --- light probe ----------------------------------------------------------------------------------

def probe_direction(width, height):
    """Unit direction of every texel centre of a width x height lat-long image, OpenEXR convention:
    s = atan2(-x, z)/2pi + 1/2, t = 1/2 - asin(y)/pi. Shape (height, width, 3)."""
    j, i = np.mgrid[0:height, 0:width]
    phi = ((i + 0.5) / width - 0.5) * 2 * math.pi
    lat = (0.5 - (j + 0.5) / height) * math.pi
    return np.stack([-np.sin(phi) * np.cos(lat), np.sin(lat), np.cos(phi) * np.cos(lat)], axis=-1)


def sky_l2(d):
    """A smooth RGB sky band-limited to l <= 2 (bright above, tinted, brighter towards +x+z), positive
    everywhere (min 0.25 of its mean)."""
    x, y, z = d[..., 0], d[..., 1], d[..., 2]
    base = 1.0 + 0.55 * y + 0.15 * x + 0.1 * z + 0.2 * (1.5 * y * y - 0.5) + 0.1 * x * z
    tint = np.array([1.0, 0.9, 1.2])
    return base[..., None] * tint


def write_probe(path, width=1024, height=512, radiance=sky_l2):
    """Writes radiance(direction) at every texel centre as a float32 RGB OpenEXR lat-long."""
    mi = _mitsuba()
    img = radiance(probe_direction(width, height)).astype(np.float32)
    mi.Bitmap(img).write(str(path))


# --- the two programs -----------------------------------------------------------------------------

def bake_json(asset, probe, out, *args):
    """Runs `prtbake bake` with JSON output; returns the parsed file."""
    cmd = [prtbake(), "bake", str(asset), "--probe", str(probe), "--convention", "openexr",
           "-o", str(out), "-q", *map(str, args)]
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} -> {r.returncode}\n{r.stderr}")
    return json.loads(Path(out).read_text())


def bake_exit_radiance(result, vertices):
    """The bake's exit radiance (RGB) at merged-mesh vertices `vertices` (one point per vertex:
    smooth normals, one albedo per prim)."""
    pv = np.asarray(result["point_vertex"])
    point_of = {int(v): p for p, v in enumerate(pv)}
    er = np.asarray(result["exit_radiance"])
    return np.array([er[point_of[int(v)]] for v in vertices])


def _mitsuba():
    """Mitsuba in its LLVM variant (vectorised, both cores). Dr.Jit needs an LLVM newer than
    Debian 12's default 14/15 (those fail to select `fminimum`): tools/test installs libllvm19, found
    here unless DRJIT_LIBLLVM_PATH says otherwise."""
    if "DRJIT_LIBLLVM_PATH" not in os.environ:
        found = sorted(Path("/usr/lib/x86_64-linux-gnu").glob("libLLVM.so.19*"))
        if found:
            os.environ["DRJIT_LIBLLVM_PATH"] = str(found[-1])
    import mitsuba as mi

    mi.set_variant("llvm_ad_rgb")
    return mi


def mitsuba_exit_radiance(meshes, probe, mesh, vertices, spp, max_depth, seed=0):
    """Mitsuba 3 exit radiance (RGB) at vertices `vertices` of `meshes[mesh]`, along their normals.

    A radiancemeter aimed exactly at a vertex can slip between the triangles that share it, so each
    one aims at a point 1e-3 of the way from the vertex to the centroid of one of its triangles (its
    interpolated normal differs from the vertex normal by ~1e-3 of the triangle's normal spread),
    from 1e-3 above the surface along the normal. max_depth 2 counts direct light only (sensor,
    surface, sky); 65 up to 64 bounces; Russian roulette off. Returns (len(vertices), 3)."""
    mi = _mitsuba()
    shapes = {}
    for k, m in enumerate(meshes):
        shape = mi.Mesh(m.name, len(m.points), len(m.faces), has_vertex_normals=True)
        p = mi.traverse(shape)
        p["vertex_positions"] = mi.Float(m.points.astype(np.float32).ravel())
        p["faces"] = mi.UInt32(m.faces.astype(np.uint32).ravel())
        p["vertex_normals"] = mi.Float(m.normals.astype(np.float32).ravel())
        p.update()
        shape.set_bsdf(mi.load_dict({"type": "twosided", "material": {
            "type": "diffuse", "reflectance": {"type": "rgb", "value": list(m.albedo)}}}))
        shapes[f"shape{k}"] = shape
    m = meshes[mesh]
    out = []
    for v in vertices:
        face = m.faces[np.where((m.faces == v).any(axis=1))[0][0]]
        aim = m.points[v] + 1e-3 * (m.points[face].mean(axis=0) - m.points[v])
        n = m.normals[v] / np.linalg.norm(m.normals[v])
        scene = mi.load_dict({
            "type": "scene",
            "integrator": {"type": "path", "max_depth": max_depth, "rr_depth": max_depth + 1},
            "sky": {"type": "envmap", "filename": str(probe)},
            "sensor": {
                "type": "radiancemeter",
                "origin": [float(c) for c in aim + 1e-3 * n],
                "direction": [float(-c) for c in n],
                "film": {"type": "hdrfilm", "width": 1, "height": 1, "pixel_format": "rgb",
                         "rfilter": {"type": "box"}},
                "sampler": {"type": "independent", "sample_count": spp},
            },
            **shapes,
        })
        out.append(np.array(mi.render(scene, seed=seed + int(v))).reshape(-1)[:3])
    return np.array(out)


def relative_errors(got, ref):
    """|got - ref| per point (mean over the RGB channels), relative to the mean reference radiance
    (the figure the issue tracker quotes)."""
    return np.abs(got - ref).mean(axis=1) / ref.mean()
