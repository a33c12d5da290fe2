"""The bake against an independent path tracer (Mitsuba 3, see reference.py) on scenes where 3-band
PRT is exact: a probe band-limited to l <= 2, so every difference is the bake's own error.

Errors are |bake - reference| per vertex (mean of RGB) relative to the mean reference radiance; the
bounds (mean <= 1.5%, max <= 8% at 4096 samples per point) are the ones the tracker set for the bake.
The reference's own noise (65536 paths per vertex, smooth sky) is about 0.4% per vertex, well below.
"""
import numpy as np
import pytest

import reference as R

ALBEDO = (0.9, 0.7, 0.4)
SAMPLES = 4096
REF_SPP = 65536
MEAN_MAX, MAX_MAX = 0.015, 0.08


@pytest.fixture(scope="module")
def probe(tmp_path_factory):
    p = tmp_path_factory.mktemp("probe") / "sky_l2.exr"
    R.write_probe(p)
    return p


def obj():
    """The dense object: a geodesic sphere (642 vertices) floating 5 cm above the floor."""
    return R.icosphere("Object", 3, (0.0, 0.55, 0.0), 0.5, ALBEDO)


def chosen_vertices(mesh, seed=1):
    """16 vertices of the lower half (where the floor's bounce matters) and 8 of the rest."""
    rng = np.random.default_rng(seed)
    low = np.where(mesh.normals[:, 1] < -0.2)[0]
    rest = np.where(mesh.normals[:, 1] >= -0.2)[0]
    return np.concatenate([rng.choice(low, 16, replace=False), rng.choice(rest, 8, replace=False)])


def compare(tmp_path, probe, meshes, kind, max_depth):
    """Bakes the scene (the object is the first prim, so its vertices come first) and returns the
    per-vertex relative errors at the chosen object vertices, with the bake's JSON."""
    asset = tmp_path / "scene.usda"
    R.write_usda(asset, meshes)
    res = R.bake_json(asset, probe, tmp_path / "bake.json", "--bands", "3", "--transfer", kind,
                      "--samples", SAMPLES, "--albedo", ",".join(map(str, ALBEDO)))
    o = meshes[0]
    idx = chosen_vertices(o)
    ref = R.mitsuba_exit_radiance(meshes, probe, 0, idx, REF_SPP, max_depth)
    got = R.bake_exit_radiance(res, idx)
    e = R.relative_errors(got, ref)
    print(f"{kind}, {len(meshes)} meshes: error mean {e.mean():.2%}, max {e.max():.2%}")
    return e, res


def test_probe_convention_and_units_agree_with_mitsuba(tmp_path, probe):
    """A convex sphere alone, unshadowed (exact, no rays): the bake's exit radiance against the path
    tracer's direct light. Checks that both read the probe in the same frame and units (an axis or
    sign error gives tens of percent). Bound 1.5% per vertex: 5 sigma of the reference's noise."""
    e, _ = compare(tmp_path, probe, [obj()], "unshadowed", 2)
    assert e.max() <= 0.015, e
    assert e.mean() <= 0.005, e


def test_shadowed_on_a_two_triangle_floor(tmp_path, probe):
    e, _ = compare(tmp_path, probe, [obj(), R.grid("Floor", 4.0, 1, ALBEDO)], "shadowed", 2)
    assert e.mean() <= MEAN_MAX and e.max() <= MAX_MAX, (e.mean(), e.max())


def test_interreflected_on_a_finely_tessellated_floor(tmp_path, probe):
    e, _ = compare(tmp_path, probe, [obj(), R.grid("Floor", 4.0, 32, ALBEDO)], "interreflected", 65)
    assert e.mean() <= MEAN_MAX and e.max() <= MAX_MAX, (e.mean(), e.max())


@pytest.mark.xfail(strict=True, reason="issue 11: a bounce off a 2-triangle floor takes the transfer "
                   "interpolated from its corners, none of which sees the object")
def test_interreflected_on_a_two_triangle_floor(tmp_path, probe):
    e, _ = compare(tmp_path, probe, [obj(), R.grid("Floor", 4.0, 1, ALBEDO)], "interreflected", 65)
    assert e.mean() <= MEAN_MAX and e.max() <= MAX_MAX, (e.mean(), e.max())
