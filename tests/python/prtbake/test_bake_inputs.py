"""prtbake.bake with a prtbake.Probe object (from an array, rotated) against `prtbake bake` of the
same probe written to a file, per-face albedo of meshes given as arrays, the build's features
against the CLI's, and the GIL released while a bake runs."""
import json
import threading

import numpy as np
import pytest

import prtbake
from conftest import COW, cli, icosphere

SETTINGS = dict(bands=3, samples=32, seed=5, transfer="interreflected")
FLAGS = ["--bands", "3", "--samples", "32", "--seed", "5", "--transfer", "interreflected"]


def write_pfm(path, img):
    """A float32 RGB Portable Float Map (little-endian, rows stored bottom to top): exact floats."""
    h, w, _ = img.shape
    with open(path, "wb") as f:
        f.write(f"PF\n{w} {h}\n-1.0\n".encode())
        f.write(np.ascontiguousarray(img[::-1], dtype="<f4").tobytes())


def sky(h=32, w=64):
    """A smooth, asymmetric lat-long sky (rows top to bottom)."""
    y, x = np.mgrid[0:h, 0:w]
    return np.stack([1 + 0.5 * np.sin(x * 2 * np.pi / w) + y / h, 1 + 0.3 * np.cos(x * 2 * np.pi / w + 1),
                     0.5 + (y / h) ** 2], axis=2).astype(np.float32)


def cli_json_bake(tmp_path, probe_file):
    out = tmp_path / "cli.json"
    cli("bake", COW, "--probe", probe_file, *FLAGS, "-o", out, "-q")
    return json.loads(out.read_text())


def needs_oiio():
    if "oiio" not in prtbake.FEATURES:
        pytest.skip("the CLI reads .pfm probes with OpenImageIO only")


def test_features_match_the_cli(tmp_path):
    """The CLI these tests compare with reads a .pfm probe iff it has `oiio`: it must be the
    module's build (an exr-crate build decodes some DWAB texels of the shipped probes differently,
    docs/python.md, so the bit-equality tests fail in the 5th digit otherwise)."""
    p = tmp_path / "sky.pfm"
    write_pfm(p, sky())
    cli_reads = cli("project", p, "--bands", "2", check=False).returncode == 0
    assert cli_reads == ("oiio" in prtbake.FEATURES), (prtbake.FEATURES, "CLI reads .pfm:", cli_reads)


def same_shape(doc_value, like):
    return np.array(doc_value, dtype=np.float64).reshape(like.shape)


def test_probe_from_array_bakes_as_the_cli_bakes_its_file(tmp_path):
    """Probe.from_image: the same floats as the .pfm file the CLI reads, so the same bake to the bit
    (the interreflected solve included)."""
    needs_oiio()
    img = sky()
    write_pfm(tmp_path / "sky.pfm", img)
    doc = cli_json_bake(tmp_path, tmp_path / "sky.pfm")
    res = prtbake.bake(str(COW), prtbake.Probe.from_image(img), **SETTINGS)
    pts = res.points
    for k in ("transfer", "exit_radiance"):
        np.testing.assert_array_equal(pts[k], same_shape(doc[k], pts[k]))
    np.testing.assert_array_equal(res.probe_sh, same_shape(doc["probe_sh"], res.probe_sh))


def test_rotated_probe_bakes_as_the_cli_bakes_the_turned_image(tmp_path):
    """A lat-long image rolled by a quarter of its width is the sky turned by -90 degrees about
    +y (the image's polar axis, openexr convention): the same quadrature points permuted, so its
    SH is the rotated SH up to rounding. Tolerance 1e-12 of the largest value: f64 rotation and
    summation-order rounding (~1e-15 measured on the SH), carried linearly to the exit radiance."""
    needs_oiio()
    img = sky()
    write_pfm(tmp_path / "turned.pfm", np.roll(img, img.shape[1] // 4, axis=1))
    doc = cli_json_bake(tmp_path, tmp_path / "turned.pfm")
    a = -np.pi / 2
    r = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])
    probe = prtbake.Probe.from_image(img).rotated(r)
    res = prtbake.bake(str(COW), probe, **SETTINGS)
    pts = res.points
    # Transfer does not depend on the probe: equal to the bit.
    np.testing.assert_array_equal(pts["transfer"], same_shape(doc["transfer"], pts["transfer"]))
    for got, want in ((res.probe_sh, same_shape(doc["probe_sh"], res.probe_sh)), (res.probe_sh, probe.sh(3)),
                      (pts["exit_radiance"], same_shape(doc["exit_radiance"], pts["exit_radiance"]))):
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12 * np.abs(want).max())
    # Not the unturned sky's.
    assert np.abs(res.probe_sh - prtbake.Probe.from_image(img).sh(3)).max() > 0.1


def test_per_face_albedo_equals_per_vertex_albedo_on_unshared_vertices():
    """Per-face (USD uniform) albedo: on a mesh whose faces share no vertex, each face's colour on
    its three vertices is the same albedo, so the interreflected bake is equal to the bit."""
    v, f = icosphere()
    tri = v[f.reshape(-1)] * 2  # 60 unshared points, 20 faces
    faces = np.arange(60, dtype=np.int32).reshape(20, 3)
    colours = np.linspace(0.1, 0.9, 60).reshape(20, 3)
    # Albedo matters only through interreflection: bake the inside too (both sides see each other).
    kw = dict(bands=3, samples=64, seed=3, transfer="interreflected")
    probe = prtbake.Probe.from_image(sky())
    face = prtbake.bake(prtbake.Mesh(tri, faces, albedo=colours), probe, **kw)
    vert = prtbake.bake(prtbake.Mesh(tri, faces, albedo=np.repeat(colours, 3, axis=0)), probe, **kw)
    for k in ("transfer", "exit_radiance"):
        np.testing.assert_array_equal(face.points[k], vert.points[k])
    # And it is the albedo that was baked: a grey mesh differs.
    grey = prtbake.bake(prtbake.Mesh(tri, faces), probe, **kw)
    assert not np.array_equal(grey.points["exit_radiance"], face.points["exit_radiance"])


def test_per_face_albedo_shapes_are_checked():
    v, f = icosphere()  # 12 points, 20 faces
    with pytest.raises(ValueError, match="albedo: 7 rows for 12 points and 20 faces"):
        prtbake.Mesh(v, f, albedo=np.full((7, 3), 0.5))
    # A tetrahedron: 4 points and 4 faces, so 4 rows need the interpolation named.
    tet_v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=np.float64)
    tet_f = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    with pytest.raises(ValueError, match="albedo_interpolation"):
        prtbake.Mesh(tet_v, tet_f, albedo=np.full((4, 3), 0.5))
    m = prtbake.Mesh(tet_v, tet_f, albedo=np.full((4, 3), 0.5), albedo_interpolation="uniform")
    assert m.albedo_interpolation == "uniform"
    assert prtbake.Mesh(tet_v, tet_f, albedo=(0.5, 0.5, 0.5)).albedo_interpolation == "vertex"


def test_other_python_threads_run_while_a_bake_runs():
    """The GIL is released during the bake: a Python thread counting in a loop advances between
    two progress callbacks of the same bake (each callback runs in the calling thread and reads
    the counter; with the GIL held by the bake, the counter could not move between them)."""
    count, stop = [0], threading.Event()

    def counter():
        while not stop.is_set():
            count[0] += 1

    seen = []
    t = threading.Thread(target=counter)
    t.start()
    try:
        prtbake.bake(str(COW), prtbake.Probe.from_image(sky()), bands=3, samples=512, threads=1,
                     progress=lambda phase, done, total: seen.append((done, total, count[0])))
    finally:
        stop.set()
        t.join()
    during = [c for d, tot, c in seen if d < tot]
    assert len(during) >= 2, f"the bake reported {seen}"
    assert during[-1] > during[0], f"the counter did not move during the bake: {seen}"
