"""Independent references for the bake: scenes built here, written as USD for prtbake and handed to
Mitsuba 3 (a path tracer that shares no code with prtbake) as the same triangles, normals, albedo and
light probe.

Scenes: smooth geodesic spheres, flat grids, and faceted quads joined at creases (an L-corner, an open
box), each face with its own vertices and flat normal.

Exit radiance at a vertex p with normal n is traced from p (`mitsuba_exit_radiance`): rays leave p
(moved off the surface by Mitsuba's own ray offset), cosine-distributed about n, Mitsuba's path
integrator gives each one's incoming radiance (no Russian roulette: `rr_depth` above `max_depth`),
and the exit radiance of the Lambertian receiver is albedo * their mean. At a crease vertex the
origin moves along the bake's ray offset instead (`offset_directions`: where creases end the
radiance has no single limit). A `radiancemeter` aimed at the surface next to p
(`radiancemeter_exit_radiance`, the previous reference) agrees on flat faces but not on a curved
mesh, where it sees a facet tilted from n.

Mitsuba's `envmap` uses the OpenEXR lat-long convention (+y up, +z at the centre column, +x at
s = 0.25), which is prtbake's `--convention openexr`; `probe_direction` below is that mapping, and
the harness test checks that both programs agree on it. A probe band-limited to l <= 2 makes 3-band PRT exact, so every difference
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


def offset_directions(meshes, mesh, vertices):
    """Per vertex of `meshes[mesh]`: the unit direction the bake moves its ray origin along (prt-core
    `bake/points/origins.rs`), and whether the vertex lies on a crease (coincides with vertices of other
    faces). The direction is the sum of the distinct unit geometric normals of the triangles at the
    vertex's position (all meshes), or the vertex normal where the sum disagrees with it. Returns
    (directions (len(vertices), 3), crease flags)."""
    pos32 = [m.points.astype(np.float32) for m in meshes]
    m = meshes[mesh]
    dirs, crease = [], []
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
        dirs.append(s / np.linalg.norm(s) if np.linalg.norm(s) > 1e-9 and s @ n > 0 else n)
        crease.append(shared > 1)
    return np.array(dirs), crease


def approach_directions(meshes, mesh, vertices):
    """Per vertex of `meshes[mesh]`, the unit direction in its surface along which the radiancemeter
    approaches it, or None where any direction gives the same radiance.

    Where a vertex coincides with vertices of other faces (a faceted crease: an L-corner, a box), the
    exit radiance near it can depend on the direction it is approached from: at the end of a crease,
    where the other face's free edge meets the vertex (the L-corner's crease ends, the box's rim
    corners), the share of the hemisphere that edge cuts off depends on it (Mitsuba's value differs by
    up to 10% between the two triangles of a coarse quad), and at a box's 3-face corner the two walls'
    shares do (~1%). The bake's rays start at the vertex offset along `offset_directions`; the part of
    that direction in the vertex's own plane is the approach whose limit the bake computes, so the
    radiancemeter approaches along it. None for vertices that coincide with no other (smooth meshes,
    the floors): the radiance there has one limit."""
    m = meshes[mesh]
    dirs, crease = offset_directions(meshes, mesh, vertices)
    out = []
    for v, d, c in zip(vertices, dirs, crease):
        n = m.normals[v] / np.linalg.norm(m.normals[v])
        u = d - (d @ n) * n
        out.append(u / np.linalg.norm(u) if c and np.linalg.norm(u) > 1e-9 else None)
    return out


def _mitsuba_shapes(mi, meshes):
    """The meshes as Mitsuba shapes (f32 positions and vertex normals as written to the USD), each
    two-sided diffuse of its albedo: {name: shape} for `mi.load_dict`."""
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
    return shapes


# Rays per Dr.Jit wavefront (whole vertices of `spp` rays each): bounds the memory of the path
# state (a few dozen floats per ray).
WAVEFRONT = 1 << 20


def mitsuba_exit_radiance(meshes, probe, mesh, vertices, spp, max_depth, seed=0, offset=1.0):
    """Mitsuba 3 exit radiance (RGB) at vertices `vertices` of `meshes[mesh]`, traced from the vertex.

    Lambertian receiver: L_out = rho/pi * integral of L_in cos over the hemisphere of the vertex
    normal n = rho * E[L_in] for directions drawn cosine-weighted about n, the quantity the bake
    computes at the vertex. So `spp` rays per vertex leave the vertex, cosine-distributed about its
    normal (the one written to the USD, which the bake shades with), and Mitsuba's path integrator
    (`integrator.sample`, no Russian roulette) gives each ray's incoming radiance; the result is
    rho * mean(L_in). max_depth counts the receiver's own bounce, as a camera ray would (the
    integrator on the rays gets max_depth - 1): 2 is direct light only (the sky where the ray
    escapes, 0 where it hits geometry), 65 up to 64 bounces.

    Origins: the vertex (its f32 position) moved along the vertex normal by `offset` times
    (1 + max|p|) * mi.math.RayEpsilon (2.7e-4 in these scenes, |p| <= 2), the offset Mitsuba's
    `spawn_ray` gives every ray it starts from a surface: over 1000 f32 ulps of the coordinates, so
    no ray hits the surface it leaves, and 1/200 of the smallest feature (the 5 cm gap under the
    sphere). Its effect is measured: 10 times closer changes the sphere's radiance by at most 0.013%
    per vertex (same random numbers, 0.003% on average). On a crease (see `offset_directions`) the
    normal would leave the origin in the other face's plane, where rays cross it at t ~ 0: there the
    origin moves along the bake's own offset direction, whose limit is the one the bake computes.

    One wavefront of whole vertices at a time (WAVEFRONT rays), each seeded from (seed, its first
    vertex): deterministic, independent across seeds. Returns (len(vertices), 3)."""
    mi = _mitsuba()
    import drjit as dr

    scene = mi.load_dict({"type": "scene", "sky": {"type": "envmap", "filename": str(probe)},
                          **_mitsuba_shapes(mi, meshes)})
    integrator = mi.load_dict({"type": "path", "max_depth": max_depth - 1,
                               "rr_depth": max_depth})
    m = meshes[mesh]
    vertices = np.asarray(vertices, dtype=np.int64)
    pts = m.points[vertices].astype(np.float32).astype(np.float64)
    n = m.normals[vertices] / np.linalg.norm(m.normals[vertices], axis=1, keepdims=True)
    dirs, crease = offset_directions(meshes, mesh, vertices)
    move = np.where(np.asarray(crease)[:, None], dirs, n)
    eps = offset * (1.0 + max(np.abs(q.points).max() for q in meshes)) * mi.math.RayEpsilon
    origins = pts + eps * move
    s = math.isqrt(spp)
    if s * s != spp:
        raise ValueError(f"spp = {spp}: a square (the directions are s x s jittered strata)")
    per = max(1, WAVEFRONT // spp)
    out = []
    for first in range(0, len(vertices), per):
        sl = slice(first, first + per)
        k = len(vertices[sl])
        o = np.repeat(origins[sl], spp, axis=0)
        f = mi.Frame3f(mi.Vector3f(*np.repeat(n[sl], spp, axis=0).T.astype(np.float32)))
        sampler = mi.load_dict({"type": "independent"})
        sampler.seed((seed + int(vertices[first])) % (1 << 32), k * spp)
        # Jittered strata of the unit square (s x s per vertex), mapped to the cosine hemisphere:
        # unbiased (each stratum's share is its area) and, the sky being smooth, far less noisy
        # than independent directions where the first segment decides (direct light).
        j = dr.arange(mi.UInt32, k * spp) % spp
        cell = mi.Point2f(mi.Float(j % s), mi.Float(j // s))
        d = f.to_world(mi.warp.square_to_cosine_hemisphere((cell + sampler.next_2d()) / s))
        ray = mi.RayDifferential3f(mi.Point3f(*o.T.astype(np.float32)), d)
        L, _, _ = integrator.sample(scene, sampler, ray)
        L = np.array(L, dtype=np.float64).T.reshape(k, spp, 3)
        out.append(L.mean(axis=1))
        del L, ray, d, f, sampler
        dr.flush_malloc_cache()
    return np.asarray(m.albedo) * np.concatenate(out)


def radiancemeter_exit_radiance(meshes, probe, mesh, vertices, spp, max_depth, seed=0, reach=1e-3):
    """The exit radiance seen by a Mitsuba `radiancemeter` aimed at the surface next to each vertex
    (RGB, (len(vertices), 3)): a cross-check of `mitsuba_exit_radiance` where the two agree, on flat
    faces, whose geometric normal is the vertex normal. (On a curved mesh the point it sees lies on
    a facet tilted from the vertex normal, and the directions between the two tangent planes run
    into the surface: ~0.3% darker on the 642-vertex sphere.)

    A meter aimed exactly at a vertex can slip between the triangles that share it, so each one
    aims at a point `reach` (1e-3) of the way from the vertex to the centroid of one of its
    triangles, from 1e-3 above the surface along the normal. At a crease vertex (see
    `approach_directions`) it aims `reach` along the bake's approach instead, moved 1e-2 reach
    towards that centroid so as not to hit an edge (the approach may run along one). max_depth as
    in `mitsuba_exit_radiance` (the meter's ray first hits the receiver); Russian roulette off."""
    mi = _mitsuba()
    shapes = _mitsuba_shapes(mi, meshes)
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


def unshadowed_exit_radiance(normals, albedo, radiance=sky_l2):
    """Exit radiance (RGB) of unshadowed Lambertian points of normals `normals` under a sky
    `radiance` that is a polynomial of degree <= 2 in the direction (band-limited to l <= 2, as
    `sky_l2`): albedo * E[L(d)] for d cosine-weighted about n, in closed form. For such L the
    5-point rule L(n)/3 + sum of L over 4 directions 60 degrees from n, 90 degrees apart, / 6 is
    exact: it has the cosine-weighted hemisphere's moments up to degree 2 (mean 1, E[d] = 2n/3,
    E[d d^T] = (I + n n^T)/4). Shape (len(normals), 3)."""
    n = np.asarray(normals, dtype=np.float64)
    n = n / np.linalg.norm(n, axis=1, keepdims=True)
    # Any tangent frame (t, b) of n.
    t = np.cross(n, np.where(np.abs(n[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]]))
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    b = np.cross(n, t)
    ring = [0.5 * n + math.sqrt(0.75) * (c * t + s * b) for c, s in ((1, 0), (0, 1), (-1, 0), (0, -1))]
    mean = radiance(n) / 3 + sum(radiance(d) for d in ring) / 6
    return mean * np.asarray(albedo)


def relative_errors(got, ref):
    """|got - ref| per point (mean over the RGB channels), relative to the mean reference radiance
    (the figure the issue tracker quotes)."""
    return np.abs(got - ref).mean(axis=1) / ref.mean()
