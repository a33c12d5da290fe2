"""Independent references for the bake: scenes built here, written as USD for prtbake and handed to
Mitsuba 3 (a path tracer that shares no code with prtbake) as the same triangles, normals, albedo and
light probe.

Scenes: smooth geodesic spheres, flat grids, and faceted quads joined at creases (an L-corner, an open
box), each face with its own vertices and flat normal.

Exit radiance at a vertex p with normal n is measured by a Mitsuba `radiancemeter` just above p looking
along -n (path integrator, no Russian roulette: `rr_depth` above `max_depth`), aimed a little inside
one of p's triangles, or at a crease vertex a little along the direction the bake's rays leave it
(`approach_directions`: where creases end the radiance has no single limit). Mitsuba's `envmap` uses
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

ROOT = Path(__file__).resolve().parents[3]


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


def quad(name, origin, du, dv, cells, albedo):
    """The parallelogram origin + s du + t dv (s, t in [0, 1]) of cells x cells quads split in 2
    triangles each, facing (and wound counter-clockwise around) du x dv, with that flat normal at
    every vertex (cells = 1: 2 triangles, vertices only at its 4 corners)."""
    origin, du, dv = (np.asarray(a, dtype=np.float64) for a in (origin, du, dv))
    s = np.linspace(0.0, 1.0, cells + 1)
    pts = np.array([origin + a * du + b * dv for b in s for a in s])
    idx = lambda i, j: j * (cells + 1) + i
    faces = []
    for j in range(cells):
        for i in range(cells):
            a, b, c, d = idx(i, j), idx(i + 1, j), idx(i + 1, j + 1), idx(i, j + 1)
            faces += [(a, b, c), (a, c, d)]
    n = np.cross(du, dv)
    return Mesh(name, pts, faces, np.tile(n / np.linalg.norm(n), (len(pts), 1)), albedo)


def join(name, parts):
    """One mesh of `parts` (in order) that keeps each part's own vertices and normals: faceted where
    parts meet (coincident vertices, no averaged normals at the crease). Albedo of the first part."""
    start = np.cumsum([0] + [len(m.points) for m in parts])
    return Mesh(name, np.concatenate([m.points for m in parts]),
                np.concatenate([m.faces + s for m, s in zip(parts, start)]),
                np.concatenate([m.normals for m in parts]), parts[0].albedo)


def l_corner(name, cells, albedo):
    """A 2 x 2 floor (y = 0, facing +y, x and z in [-1, 1]) and a 2 x 2 wall (z = -1, facing +z, up
    to y = 2) meeting at a right angle along the shared edge y = 0, z = -1; each a `quad` of its
    own vertices (floor first)."""
    return join(name, [quad("floor", (-1, 0, -1), (0, 0, 2), (2, 0, 0), cells, albedo),
                       quad("wall", (-1, 0, -1), (2, 0, 0), (0, 2, 0), cells, albedo)])


def open_box(name, cells, albedo):
    """The inside of a 2 x 2 x 2 box without its top (x, z in [-1, 1], y in [0, 2]): the bottom and
    four walls, each a `quad` of its own vertices facing inward (bottom first, then z = -1, z = 1,
    x = -1, x = 1)."""
    return join(name, [
        quad("bottom", (-1, 0, -1), (0, 0, 2), (2, 0, 0), cells, albedo),
        quad("back", (-1, 0, -1), (2, 0, 0), (0, 2, 0), cells, albedo),
        quad("front", (-1, 0, 1), (0, 2, 0), (2, 0, 0), cells, albedo),
        quad("left", (-1, 0, -1), (0, 2, 0), (0, 0, 2), cells, albedo),
        quad("right", (1, 0, -1), (0, 0, 2), (0, 2, 0), cells, albedo)])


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

class BakeFailed(RuntimeError):
    """`prtbake bake` exited with an error (the message has its command line and stderr)."""


class MissingField(KeyError):
    """The bake's JSON lacks a field the test reads (a bake older than the test)."""

    def __str__(self):
        return str(self.args[0])


def bake_json(asset, probe, out, *args):
    """Runs `prtbake bake` with JSON output; returns the parsed file."""
    cmd = [prtbake(), "bake", str(asset), "--probe", str(probe), "--convention", "openexr",
           "-o", str(out), "-q", *map(str, args)]
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        raise BakeFailed(f"{' '.join(cmd)} -> {r.returncode}\n{r.stderr}")
    return json.loads(Path(out).read_text())


def _per_vertex(result, field, vertices):
    """Per-point field `field` of a bake's JSON at merged-mesh vertices `vertices` (one point per
    vertex: vertex normals, one albedo per prim)."""
    if field not in result:
        raise MissingField(f"the bake's JSON has no `{field}` (prtbake {result.get('version', '?')}, "
                           f"{os.environ.get('PRTBAKE') or 'target/release/prtbake'}): a bake that "
                           f"writes it is needed")
    point_of = {int(v): p for p, v in enumerate(result["point_vertex"])}
    values = np.asarray(result[field], dtype=np.float64)
    return np.array([values[point_of[int(v)]] for v in vertices])


def bake_exit_radiance(result, vertices):
    """The bake's exit radiance (RGB) at merged-mesh vertices `vertices`."""
    return _per_vertex(result, "exit_radiance", vertices)


def bake_exit_radiance_error(result, vertices):
    """The bake's own 1-sigma estimate (RGB) of the total error of its exit radiance at merged-mesh
    vertices `vertices` (`exit_radiance_error`: noise, bounce noise and bounce discretisation).
    Raises MissingField for a bake that does not write it."""
    return _per_vertex(result, "exit_radiance_error", vertices)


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


def approach_directions(meshes, mesh, vertices):
    """Per vertex of `meshes[mesh]`, the unit direction in its surface along which the radiancemeter
    approaches it, or None where any direction gives the same radiance.

    Where a vertex coincides with vertices of other faces (a faceted crease: an L-corner, a box), the
    exit radiance near it can depend on the direction it is approached from: at the end of a crease,
    where the other face's free edge meets the vertex (the L-corner's crease ends, the box's rim
    corners), the share of the hemisphere that edge cuts off depends on it (Mitsuba's value differs by
    up to 10% between the two triangles of a coarse quad), and at a box's 3-face corner the two walls'
    shares do (~1%). The bake's rays start at the vertex offset along the sum of the distinct
    geometric normals of the triangles at that position (prt-core `bake/ray_origins.rs`); the part of
    that direction in the vertex's own plane is the approach whose limit the bake computes, so the
    reference approaches along it. None for vertices that coincide with no other (smooth meshes, the
    floors): the radiance there has one limit."""
    pos32 = [m.points.astype(np.float32) for m in meshes]
    m = meshes[mesh]
    out = []
    for v in vertices:
        p = pos32[mesh][v]
        normals, shared = [], 0
        for k, other in enumerate(meshes):
            same = np.where((pos32[k] == p).all(axis=1))[0]
            shared += len(same)
            for f in other.faces[np.isin(other.faces, same).any(axis=1)]:
                a, b, c = other.points[f]
                g = np.cross(b - a, c - a)
                g /= np.linalg.norm(g)
                if not any(np.linalg.norm(g - h) <= 1e-6 for h in normals):
                    normals.append(g)
        n = m.normals[v] / np.linalg.norm(m.normals[v])
        s = np.sum(normals, axis=0)
        d = s / np.linalg.norm(s) if np.linalg.norm(s) > 1e-9 and s @ n > 0 else n
        u = d - (d @ n) * n
        out.append(u / np.linalg.norm(u) if shared > 1 and np.linalg.norm(u) > 1e-9 else None)
    return out


def mitsuba_exit_radiance(meshes, probe, mesh, vertices, spp, max_depth, seed=0, reach=1e-3):
    """Mitsuba 3 exit radiance (RGB) at vertices `vertices` of `meshes[mesh]`, along their normals.

    A radiancemeter aimed exactly at a vertex can slip between the triangles that share it, so each
    one aims at a point `reach` (1e-3) of the way from the vertex to the centroid of one of its
    triangles (its interpolated normal differs from the vertex normal by ~1e-3 of the triangle's
    normal spread), from 1e-3 above the surface along the normal. At a crease vertex (see
    `approach_directions`) it aims `reach` along the bake's approach instead, moved 1e-2 reach
    towards that centroid so as not to hit an edge (the approach may run along one). max_depth 2
    counts direct light only (sensor, surface, sky); 65 up to 64 bounces; Russian roulette off.
    Returns (len(vertices), 3)."""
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
    for v, u in zip(vertices, approach_directions(meshes, mesh, vertices)):
        face = m.faces[np.where((m.faces == v).any(axis=1))[0][0]]
        c = m.points[face].mean(axis=0) - m.points[v]
        if u is None:
            aim = m.points[v] + reach * c
        else:
            aim = m.points[v] + reach * (u + 1e-2 * c / np.linalg.norm(c))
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
