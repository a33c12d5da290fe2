"""The bake against an independent path tracer (Mitsuba 3, see reference.py) on scenes where 3-band
PRT is exact: a probe band-limited to l <= 2, so every difference is the bake's own error.

Errors are |bake - reference| per vertex (mean of RGB) relative to the mean reference radiance, the
bake at 4096 samples per point. The reference is traced from the vertex (reference.py,
`mitsuba_exit_radiance`: 65536 rays per vertex, cosine-distributed about the vertex normal, Mitsuba's
path integrator on each); its own noise, measured between two seeds, is per vertex 0.08% mean
(0.19% max) on the sphere over the floor interreflected, 0.02% (0.06%) in direct light, 0.05%
(0.17%) on the 8x8 L-corner, 0.15% (0.82%) in the 4x4 open box; its one bias, Mitsuba's lookup of
the 1024 x 512 probe, is 0.02% mean (0.09% max) on the sphere alone. The bake is bit-identical
whatever the machine and thread count, so on another machine only the reference moves, by about its
noise. Bounds: mean <= 0.5%, max <= 1% on the open scenes (sphere over the floor, L-corner),
mean <= 1%, max <= 3% in the open box (the tracker's were 1.5% and 8%, set when the reference was a
radiancemeter next to the vertex, 0.2-0.3% dark on the sphere).

Scenes (albedo (0.9, 0.7, 0.4) throughout, RGB transfer):
- a 642-vertex sphere alone (unshadowed: probe frame and units), and 5 cm above a 4 x 4 floor of 2
  triangles or of 32 x 32 cells (shadowed, interreflected), measured at 24 sphere vertices;
- an L-corner: a floor and a wall quad meeting at a right angle, faceted (each its own vertices and
  flat normal), of 2 triangles each or 8 x 8 cells, interreflected, measured at every vertex;
- a cavity: the inside of an open 2 x 2 x 2 box (bottom and four walls facing inward, faceted), each
  face 2 triangles or 4 x 4 cells, interreflected, measured at every vertex. Three quarters of the
  bottom's hemisphere is wall, so bounces carry much of the light.
The coarse variants have vertices only at the quads' corners: the box's are all at its corners, half
the L-corner's at the ends of its crease. There the radiance's limit depends on the direction the
vertex is approached from (up to 10% between the two triangles of a quad), so the reference's rays
leave from the vertex moved along the bake's own ray offset (see reference.offset_directions; the
harness test checks that value is the limit). References are cached by surface and position: the
coarse variants reuse the fine ones'.

A bounce ray that hits a big triangle would take the transfer interpolated from its 3 corners, which
misses what the triangle's interior sees: the floor right under the sphere, the middle of a box face.
The bake's gather refinement puts hidden gather points there; the coarse variants check it (without
it: 6% mean, 21% max on the 2-triangle floor; box red 2-5% low). The box's error without refinement
shrank with subdivision whatever the sample count (mean 2.4% at 1 and 2x2 cells a face, 1.3% at 4x4,
0.6% at 8x8, 0.4% at 16x16): it was discretisation, not noise.

The reported-error tests check the bake's own 1-sigma estimate of its exit radiance error
(`exit_radiance_error`: noise, bounce noise and gather discretisation) against the error measured
here: the ratio of the RMS over the vertices must be within a factor 2, including a bake with the
refinement off, whose error is mostly discretisation.
"""
from collections import namedtuple

import numpy as np
import pytest

import reference as R

ALBEDO = (0.9, 0.7, 0.4)
SAMPLES = 4096
REF_SPP = 65536
# Bounds of the bake's error (mean and max over the vertices), at SAMPLES. Measured with the vertex
# reference: at most 0.20% mean and 0.46% max on the open scenes (the max at the L-corner's crease
# ends), 0.51% and 1.39% in the box, whose error is mostly the bake's bounce discretisation. The
# bounds are about twice that. The bake is bit-identical on any machine; the reference is not (Dr.Jit's
# vector width and math differ between CPUs), so the headroom is sized to the reference's noise
# between two seeds (see above): 0.3% over the mean, 3-4 times its mean noise, and 0.54% over the
# max on the open scenes, 1.6% in the box, about 3 and 2 times the largest two-seed difference.
MEAN_MAX, MAX_MAX = 0.005, 0.01
CAVITY_MEAN_MAX, CAVITY_MAX_MAX = 0.01, 0.03
# Samples of the reported-error bakes: low, so that the measured error is the bake's and not the
# reference's. The bake's scrambled Sobol sampling converges fast on these smooth scenes: its RMS error
# on the sphere over the 32x32 floor is 0.39% at 256 samples, 1.1% at 64 (the 8x8 L-corner: 0.46%,
# 1.6%), against the references' 0.04-0.16% RMS (65536 paths; the radiancemeter's were 0.1-0.2%). At
# 64 the reference adds at most ~2% to the measured variance (1% to the ratio); at 256 it would add
# 1-3% on the sphere and the L-corner (10-15% with the radiancemeter). The ratio bounds (a factor
# 2) are the tracker's for the bake's error estimate, not set by the reference (the vertex reference
# moved the ratios by at most 0.05): an RMS over 8-24 vertices of a 64-sample bake is itself uncertain
# by 15-25%, so they stay.
ERROR_SAMPLES = 64

# `family` names the surfaces Mitsuba sees (the same for every tessellation of the same flat
# quads): scenes of one family share their references.
Scene = namedtuple("Scene", "family meshes mesh vertices")


@pytest.fixture(scope="module")
def probe(tmp_path_factory):
    p = tmp_path_factory.mktemp("probe") / "sky_l2.exr"
    R.write_probe(p)
    return p


class References:
    """Mitsuba exit radiance, rendered once per module and shared by the tests that measure the same
    surfaces (scene family), light and depth: cached by family, max_depth, vertex position and
    normal. The L-corner's and the box's coarse vertices are among their fine variants' (the same
    flat quads), and the sphere's two floors are the same square, so those scenes render once."""

    def __init__(self, probe):
        self.probe = probe
        self.cache = {}

    def __call__(self, scene, max_depth):
        m = scene.meshes[scene.mesh]
        keys = [(scene.family, max_depth, tuple(m.points[v].astype(np.float32)), tuple(m.normals[v]))
                for v in scene.vertices]
        todo = [i for i, k in enumerate(keys) if k not in self.cache]
        if todo:
            got = R.mitsuba_exit_radiance(scene.meshes, self.probe, scene.mesh,
                                          [scene.vertices[i] for i in todo], REF_SPP, max_depth)
            for i, rgb in zip(todo, got):
                self.cache[keys[i]] = rgb
        return np.array([self.cache[k] for k in keys])


@pytest.fixture(scope="module")
def references(probe):
    return References(probe)


def obj():
    """The dense object: a geodesic sphere (642 vertices) floating 5 cm above the floor."""
    return R.icosphere("Object", 3, (0.0, 0.55, 0.0), 0.5, ALBEDO)


def chosen_vertices(mesh, seed=1):
    """16 vertices of the lower half (where the floor's bounce matters) and 8 of the rest."""
    rng = np.random.default_rng(seed)
    low = np.where(mesh.normals[:, 1] < -0.2)[0]
    rest = np.where(mesh.normals[:, 1] >= -0.2)[0]
    return np.concatenate([rng.choice(low, 16, replace=False), rng.choice(rest, 8, replace=False)])


def sphere_alone():
    o = obj()
    return Scene("sphere", [o], 0, chosen_vertices(o))


def sphere_over_floor(cells):
    """The sphere over a 4 x 4 floor of cells x cells quads (1: 2 triangles), measured on the sphere
    (the first prim, so its vertices come first in the bake)."""
    o = obj()
    return Scene("sphere over floor", [o, R.grid("Floor", 4.0, cells, ALBEDO)], 0, chosen_vertices(o))


def l_corner(cells):
    m = R.l_corner("Corner", cells, ALBEDO)
    return Scene("L-corner", [m], 0, np.arange(len(m.points)))


def open_box(cells):
    m = R.open_box("Box", cells, ALBEDO)
    return Scene("open box", [m], 0, np.arange(len(m.points)))


def bake(tmp_path, probe, scene, kind, samples, *extra):
    """Bakes the scene (RGB albedo) to JSON; returns it and the merged-mesh indices of the scene's
    measured vertices (the prims' vertices follow one another in order)."""
    asset = tmp_path / "scene.usda"
    R.write_usda(asset, scene.meshes)
    res = R.bake_json(asset, probe, tmp_path / "bake.json", "--bands", "3", "--transfer", kind,
                      "--samples", samples, "--albedo", ",".join(map(str, ALBEDO)), *extra)
    first = sum(len(m.points) for m in scene.meshes[:scene.mesh])
    return res, first + np.asarray(scene.vertices)


def compare(tmp_path, references, scene, kind, max_depth):
    """Bakes the scene at SAMPLES and returns the per-vertex relative errors at its measured
    vertices, with the bake's JSON."""
    res, idx = bake(tmp_path, references.probe, scene, kind, SAMPLES)
    ref = references(scene, max_depth)
    got = R.bake_exit_radiance(res, idx)
    e = R.relative_errors(got, ref)
    print(f"{kind}, {describe(scene)}: error mean {e.mean():.2%}, max {e.max():.2%}")
    return e, res


def describe(scene):
    tris = "+".join(str(len(m.faces)) for m in scene.meshes)
    return f"{scene.family} ({tris} triangles, {len(scene.vertices)} vertices)"


def assert_bounds(e, scene):
    """The bake's error bounds: the cavity's (bounce-heavy, see CAVITY_MEAN_MAX) or the others'."""
    mean_max, max_max = ((CAVITY_MEAN_MAX, CAVITY_MAX_MAX) if scene.family == "open box"
                         else (MEAN_MAX, MAX_MAX))
    assert e.mean() <= mean_max and e.max() <= max_max, (e.mean(), e.max())


def reported_vs_measured(tmp_path, references, scene, kind, max_depth, samples, *extra):
    """Ratio of the bake's measured exit radiance error to the error it reports, at the scene's
    vertices: RMS over vertices of |bake - reference| (mean over RGB) over RMS of
    `exit_radiance_error` (mean over RGB). A faithful 1-sigma estimate gives about 1. Asserts
    the coverage at 2 sigma point by point.

    Bakes at `samples` (ERROR_SAMPLES: low, so that the bake's error dominates the reference's
    noise); the bake's JSON is read before Mitsuba renders anything, so a bake without the field
    fails at once (R.MissingField)."""
    res, idx = bake(tmp_path, references.probe, scene, kind, samples, *extra)
    reported = R.bake_exit_radiance_error(res, idx).mean(axis=1)
    got = R.bake_exit_radiance(res, idx)
    ref = references(scene, max_depth)
    measured = np.abs(got - ref).mean(axis=1)
    rms = lambda x: float(np.sqrt(np.mean(x * x)))
    ratio = rms(measured) / rms(reported)
    coverage = float(np.mean(measured <= 2 * reported))
    scale = ref.mean()
    flags = "".join(f" {a}" for a in extra)
    print(f"{kind}, {describe(scene)}, {samples} samples{flags}: error RMS measured "
          f"{rms(measured) / scale:.2%}, reported {rms(reported) / scale:.2%}, ratio {ratio:.2f}, "
          f"coverage at 2 sigma {coverage:.0%}")
    # Point by point: twice the reported 1-sigma error covers the measured error at 85% of each
    # scene's vertices (a Gaussian estimate covers 95%; 21 of 24), and at 90% of the suite's
    # (test_reported_error_covers_90_percent_of_the_suites_vertices). Measured: 90-100% per scene
    # (docs/accuracy.md).
    _COVERAGE[(describe(scene), extra)] = (int(np.sum(measured <= 2 * reported)), len(measured))
    assert coverage >= 0.85, coverage
    return ratio


# Per coverage case, (vertices covered at 2 sigma, vertices): filled by reported_vs_measured, read
# by the suite-wide check.
_COVERAGE = {}

# The scenes whose reported error is checked (the tests below), with their extra bake flags.
COVERAGE_CASES = [
    (lambda: sphere_over_floor(32), ()),
    (lambda: l_corner(8), ()),
    (lambda: l_corner(1), ()),
    (lambda: open_box(4), ()),
    (lambda: open_box(1), ()),
    (lambda: sphere_over_floor(1), ("--gather-refine", "off")),
]


# --- the harness ---------------------------------------------------------------------------------

def test_probe_convention_and_units_agree_with_mitsuba(tmp_path, references):
    """A convex sphere alone, unshadowed (exact, no rays): the bake's exit radiance against the path
    tracer's direct light. Checks that both read the probe in the same frame and units (an axis or
    sign error gives tens of percent). Measured: 0.02% mean, 0.09% max, what the reference differs
    from the closed form by (Mitsuba's lookup of the probe; its noise here is 0.001%): bounds 0.1%
    mean, 0.3% max, 3-5 times that (they were 0.5% and 1.5% with the radiancemeter reference, 0.25%
    dark here)."""
    e, _ = compare(tmp_path, references, sphere_alone(), "unshadowed", 2)
    assert e.max() <= 0.003, e
    assert e.mean() <= 0.001, e


def test_reference_is_the_closed_form_on_a_sphere_alone(references):
    """The reference itself, where the answer is known: the convex sphere alone sees the whole sky
    from every vertex (no ray leaving a vertex along its normal's hemisphere meets the sphere), so
    its exit radiance is rho * E[L(d)], d cosine-weighted about the vertex normal, in closed form
    for the l <= 2 sky (reference.unshadowed_exit_radiance). Rays uniform over the hemisphere,
    or cosine about a facet's normal (5 degrees off), or a missing rho are off by up to several
    percent; the radiancemeter next to the vertex, which sees a facet tilted from it, is 0.25% dark
    here (it fails the mean bound). Measured: 0.02% mean, 0.09% max, the same for two seeds (the
    reference's noise here is 0.001%), and half that with a probe of twice the resolution (0.05%
    and 0.17% at 512 x 256, 0.012% and 0.045% at 2048 x 1024): first order in the texel size, the
    bias of Mitsuba's lookup of the 1024 x 512 lat-long probe. Bounds 0.1% mean, 0.3% max: 3-5 times
    that."""
    scene = sphere_alone()
    got = references(scene, 2)
    want = R.unshadowed_exit_radiance(scene.meshes[0].normals[scene.vertices], ALBEDO)
    e = R.relative_errors(got, want)
    print(f"reference vs closed form, sphere alone: mean {e.mean():.3%}, max {e.max():.3%}")
    assert e.mean() <= 0.001 and e.max() <= 0.003, e


def test_reference_at_a_crease_is_its_limit(probe):
    """The coarse box's vertices and half the coarse L-corner's lie on creases, all at crease ends or
    box corners, where the radiance's limit depends on the direction of approach: the reference's
    rays leave from the vertex moved along the bake's own ray offset (reference.offset_directions),
    by Mitsuba's spawn offset (~3e-4 here). Two checks, interreflected:
    - moving the origins 10 times closer (the same random numbers) changes the radiance by at most
      1%: the offset is small enough that the value is the limit along that direction. Measured:
      0.07% max on the L-corner, 0.34% in the box at 16384 paths (0.06% and 0.22% at 65536, about
      the renders' noise: two seeds differ by 0.12% and 0.30% max there); 10 times further out
      (3e-3) the box is 0.7% off.
    - the flat faces' geometric normal is their vertex normal, so there the radiancemeter of the
      previous reference (aimed at the surface 1e-3 from the vertex along the same approach) sees
      the same light: the two agree within 2% at 16384 paths each (measured: 0.58% max on the
      L-corner, 1.18% in the box; 0.21% and 0.62% at 65536 paths; the meter's 1e-3 reach costs up
      to ~0.5% at the box's 3-face corners). This one catches a wrong origin: moved along the
      vertex normal it stays in the other face's plane, and rays leak through that face (9% mean,
      14% max on the L-corner, 42% and 107% in the box), which the first check cannot see (the
      leak is the same 10 times closer). A meter that slips between triangles gives tens of
      percent too."""
    for m, creases in ((R.l_corner("Corner", 1, ALBEDO), 4), (R.open_box("Box", 1, ALBEDO), 20)):
        v = [i for i, u in enumerate(R.approach_directions([m], 0, range(len(m.points))))
             if u is not None]
        assert len(v) == creases, v
        ref = R.mitsuba_exit_radiance([m], probe, 0, v, 16384, 65)
        near = R.mitsuba_exit_radiance([m], probe, 0, v, 16384, 65, offset=0.1)
        meter = R.radiancemeter_exit_radiance([m], probe, 0, v, 16384, 65)
        e = R.relative_errors(near, ref)
        f = R.relative_errors(meter, ref)
        print(f"{m.name}: reference from 10x closer: mean {e.mean():.2%}, max {e.max():.2%}; "
              f"radiancemeter: mean {f.mean():.2%}, max {f.max():.2%}")
        assert e.max() <= 0.01, e
        assert f.max() <= 0.02, f


# --- the bake's error bounds ----------------------------------------------------------------------

def test_shadowed_on_a_two_triangle_floor(tmp_path, references):
    scene = sphere_over_floor(1)
    e, _ = compare(tmp_path, references, scene, "shadowed", 2)
    assert_bounds(e, scene)


def test_interreflected_on_a_finely_tessellated_floor(tmp_path, references):
    scene = sphere_over_floor(32)
    e, _ = compare(tmp_path, references, scene, "interreflected", 65)
    assert_bounds(e, scene)


def test_interreflected_on_a_two_triangle_floor(tmp_path, references):
    scene = sphere_over_floor(1)
    e, _ = compare(tmp_path, references, scene, "interreflected", 65)
    assert_bounds(e, scene)


@pytest.mark.parametrize("cells", [8, 1], ids=["8x8", "2-triangle"])
def test_interreflected_l_corner(tmp_path, references, cells):
    """Floor and wall light each other across the crease. The 8x8 variant runs first: its vertices
    include the 2-triangle variant's, whose references it then reuses."""
    scene = l_corner(cells)
    e, _ = compare(tmp_path, references, scene, "interreflected", 65)
    assert_bounds(e, scene)


@pytest.mark.parametrize("cells", [4, 1], ids=["4x4", "2-triangle"])
def test_interreflected_open_box(tmp_path, references, cells):
    """A cavity: most of what each face sees is the other faces, at albedo up to 0.9."""
    scene = open_box(cells)
    e, _ = compare(tmp_path, references, scene, "interreflected", 65)
    assert_bounds(e, scene)


# --- the bake's reported error against its measured error -----------------------------------------

def test_reported_error_on_a_finely_tessellated_floor(tmp_path, references):
    ratio = reported_vs_measured(tmp_path, references, sphere_over_floor(32), "interreflected", 65,
                                 ERROR_SAMPLES)
    assert 0.5 <= ratio <= 2, ratio


@pytest.mark.parametrize("cells", [8, 1], ids=["8x8", "2-triangle"])
def test_reported_error_l_corner(tmp_path, references, cells):
    ratio = reported_vs_measured(tmp_path, references, l_corner(cells), "interreflected", 65,
                                 ERROR_SAMPLES)
    assert 0.5 <= ratio <= 2, ratio


@pytest.mark.parametrize("cells", [4, 1], ids=["4x4", "2-triangle"])
def test_reported_error_open_box(tmp_path, references, cells):
    """The 2-triangle box's error is mostly bounce discretisation, which must be reported too."""
    ratio = reported_vs_measured(tmp_path, references, open_box(cells), "interreflected", 65,
                                 ERROR_SAMPLES)
    assert 0.5 <= ratio <= 2, ratio


def test_reported_error_on_a_two_triangle_floor_without_gather_refinement(tmp_path, references):
    """Without gather refinement the 2-triangle floor's bounce discretisation error is large (6%
    mean at 4096 samples in the current bake): it must be reported."""
    ratio = reported_vs_measured(tmp_path, references, sphere_over_floor(1), "interreflected", 65,
                                 ERROR_SAMPLES, "--gather-refine", "off")
    assert 0.5 <= ratio <= 2, ratio


def test_reported_error_covers_90_percent_of_the_suites_vertices(tmp_path_factory, references):
    """Over all the scenes above, twice the reported 1-sigma error covers the measured error at 90%
    or more of the vertices (a faithful Gaussian estimate covers 95%). Per scene the bound is 85%
    (the small scenes have 8-24 vertices: one vertex is 4-12%); pooled over the 363 vertices one
    is 0.3%. Measured: 334 of 363 (92%). Cases that did not run before this test (a -k selection)
    are baked here."""
    covered = total = 0
    for make, extra in COVERAGE_CASES:
        scene = make()
        key = (describe(scene), extra)
        if key not in _COVERAGE:
            reported_vs_measured(tmp_path_factory.mktemp("coverage"), references, scene,
                                 "interreflected", 65, ERROR_SAMPLES, *extra)
        c, n = _COVERAGE[key]
        covered, total = covered + c, total + n
    print(f"coverage at 2 sigma over the suite: {covered} of {total} vertices")
    assert covered >= 0.9 * total, (covered, total)
