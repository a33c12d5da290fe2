"""prtbake.bake against `prtbake bake`: the same settings and seed give the same bytes (but the
wall-clock entries), the arrays are what the files hold, and errors and Ctrl-C behave as a Python
user expects."""
import json
import logging
import math
import os
import signal
import threading

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, Vt

import prtbake
from conftest import COW, PROBE, SPHERE_FLOOR, cli, icosphere

BASE = ["--convention", "blender", "--bands", "3", "--samples", "32", "--seed", "5"]
PY_BASE = dict(convention="blender", bands=3, samples=32, seed=5)

# One bake per case, with the CLI flags and the same settings as Python keywords.
CASES = {
    "usda_override": (SPHERE_FLOOR, "usda", [], {}),
    "usdc_glossy_flatten": (SPHERE_FLOOR, "usdc", ["--glossy", "--flatten"], dict(glossy=True, flatten=True)),
    "json_shadowed_rgb": (COW, "json", ["--transfer", "shadowed", "--albedo", "0.5,0.25,1"],
                          dict(transfer="shadowed", albedo=(0.5, 0.25, 1.0))),
}


def without_timings(text):
    """A layer's text without the wall-clock entries (`prtbake:seconds`, and the report, which
    holds the timings and measured memory): the rest is equal to the bit."""
    lines = text.splitlines()
    kept = [l for l in lines if '"prtbake:seconds"' not in l and '"prtbake:report"' not in l]
    assert len(kept) == len(lines) - 2
    return "\n".join(kept)


def layer_text(path):
    if path.suffix == ".usdc":
        return Sdf.Layer.OpenAsAnonymous(str(path)).ExportToString()
    return path.read_text()


@pytest.mark.parametrize("case", sorted(CASES))
def test_write_equals_cli_bytes(tmp_path, case):
    asset, ext, flags, kw = CASES[case]
    cli_out, py_out = tmp_path / f"cli.{ext}", tmp_path / f"py.{ext}"
    cli("bake", asset, "--probe", PROBE, *BASE, *flags, "-o", cli_out, "-q")
    res = prtbake.bake(str(asset), str(PROBE), **PY_BASE, **kw)
    res.write(py_out)
    if ext == "json":
        # The JSON result leaves the timings out: every byte equal.
        assert py_out.read_bytes() == cli_out.read_bytes()
        doc = json.loads(py_out.read_text())
        pts = res.points
        np.testing.assert_array_equal(np.array(doc["transfer"]).reshape(pts["transfer"].shape), pts["transfer"])
        np.testing.assert_array_equal(np.array(doc["point_vertex"]), pts["vertex"])
    else:
        assert without_timings(layer_text(py_out)) == without_timings(layer_text(cli_out))
    # The arrays are the primvars the file holds.
    stage = Usd.Stage.Open(str(py_out)) if ext != "json" else None
    for path, prim in (res.prims.items() if stage else []):
        pv = UsdGeom.PrimvarsAPI(stage.GetPrimAtPath(path)).GetPrimvar("prt:transfer")
        t = prim.transfer
        assert t.dtype == np.float32 and t.flags.c_contiguous and t.shape[2] == 9
        np.testing.assert_array_equal(np.array(pv.Get(), dtype=np.float32).reshape(t.shape[0], 9, -1),
                                      t.transpose(0, 2, 1))
        assert pv.GetInterpolation() == prim.interpolation
        m = prim.transfer_matrix
        mv = UsdGeom.PrimvarsAPI(stage.GetPrimAtPath(path)).GetPrimvar("prt:transferMatrix")
        assert (m is not None) == bool(mv)
        if m is not None:
            e, g = m.shape[:2]
            usd = np.array(mv.Get(), dtype=np.float32).reshape(e, 81, g).transpose(0, 2, 1)
            np.testing.assert_array_equal(usd.reshape(m.shape), m)


def test_report_and_plan_are_the_cli_report(tmp_path):
    rep = tmp_path / "cli_report.json"
    cli("bake", COW, "--probe", PROBE, *BASE, "-o", tmp_path / "cli.json", "--report", rep, "-q")
    res = prtbake.bake(str(COW), str(PROBE), **PY_BASE)
    res.write(tmp_path / "py.json", report=tmp_path / "py_report.json")
    a, b = (json.loads(p.read_text()) for p in (rep, tmp_path / "py_report.json"))
    for d in (a, b):
        d["report"].pop("timings")
        d["report"].pop("memory")
    assert a == b
    assert res.plan == a["plan"]
    assert res.band_truncation == a["band_truncation"]
    assert res.probe_sh.shape == (9, 3)


def test_mesh_arrays_unshadowed_closed_form():
    """Unshadowed transfer of meshes given as arrays: T_lm = (rho/pi) A_l y_lm(n) at each
    vertex's given normal. Tolerance 1e-6: computed in closed form in f64, stored as f32
    (relative rounding 6e-8 of values below 0.5)."""
    v, f = icosphere()
    n = v @ np.array([[0.0, 0.6, 0.8], [1.0, 0.0, 0.0], [0.0, 0.8, -0.6]]).T  # any unit normals
    albedo = np.linspace(0.2, 0.9, 36).reshape(12, 3)
    res = prtbake.bake(prtbake.Mesh(v * 2, f, normals=n, albedo=albedo, name="ico"), str(PROBE),
                       transfer="unshadowed", bands=3, convention="blender")
    prim = res.prims["/World/ico"]
    assert prim.interpolation == "vertex" and prim.transfer.shape == (12, 3, 9)
    a = np.repeat(prtbake.sh.clamped_cosine(3) * np.sqrt(4 * np.pi / (2 * np.arange(3) + 1)), [1, 3, 5])
    y = prtbake.sh.eval(n.astype(np.float32).astype(np.float64), 3)
    ref = albedo.astype(np.float32)[:, :, None] / math.pi * (a * y)[:, None, :]
    np.testing.assert_allclose(prim.transfer, ref, rtol=0, atol=1e-6)


def square_scene_stage():
    """An in-memory stage: an icosphere above a floor quad, z up."""
    stage = Usd.Stage.CreateInMemory()
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    stage.SetDefaultPrim(UsdGeom.Xform.Define(stage, "/World").GetPrim())
    v, f = icosphere()
    ball = UsdGeom.Mesh.Define(stage, "/World/Ball")
    ball.CreatePointsAttr(Vt.Vec3fArray([Gf.Vec3f(*(p * 0.5 + [0, 0, 0.8])) for p in v]))
    ball.CreateFaceVertexCountsAttr([3] * len(f))
    ball.CreateFaceVertexIndicesAttr([int(i) for i in f.reshape(-1)])
    floor = UsdGeom.Mesh.Define(stage, "/World/Floor")
    floor.CreatePointsAttr([Gf.Vec3f(-2, -2, 0), Gf.Vec3f(2, -2, 0), Gf.Vec3f(2, 2, 0), Gf.Vec3f(-2, 2, 0)])
    floor.CreateFaceVertexCountsAttr([4])
    floor.CreateFaceVertexIndicesAttr([0, 1, 2, 3])
    floor.CreateDisplayColorAttr([Gf.Vec3f(0.6, 0.5, 0.4)])
    return stage


def test_in_memory_stage_primvars_equal_cli_override_layer(tmp_path):
    stage = square_scene_stage()
    res = prtbake.bake(stage, PROBE, **PY_BASE, transfer="interreflected")
    # The CLI bakes the same stage saved to a file, as an override layer.
    src = tmp_path / "scene.usda"
    stage.GetRootLayer().Export(str(src))
    cli_out = tmp_path / "cli_prt.usda"
    cli("bake", src, "--probe", PROBE, *BASE, "--transfer", "interreflected", "-o", cli_out, "-q")
    # The primvars written back with usd-core from the returned arrays, on an override layer.
    mine = tmp_path / "py_prt.usda"
    layer = Usd.Stage.CreateNew(str(mine))
    layer.GetRootLayer().subLayerPaths.append("scene.usda")
    for path, prim in res.prims.items():
        over = layer.OverridePrim(path)
        t = prim.transfer
        typ = Sdf.ValueTypeNames.FloatArray if t.shape[1] == 1 else Sdf.ValueTypeNames.Float3Array
        pv = UsdGeom.PrimvarsAPI(over).CreatePrimvar("prt:transfer", typ, prim.interpolation, t.shape[2])
        usd = t.transpose(0, 2, 1).reshape(-1) if t.shape[1] == 1 else t.transpose(0, 2, 1).reshape(-1, 3)
        pv.Set(Vt.FloatArray.FromNumpy(usd) if t.shape[1] == 1 else Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(usd)))
        err = UsdGeom.PrimvarsAPI(over).CreatePrimvar("prt:transferError", Sdf.ValueTypeNames.FloatArray,
                                                       prim.interpolation)
        err.Set(Vt.FloatArray.FromNumpy(prim.transfer_error))
    layer.Save()
    theirs, ours = Usd.Stage.Open(str(cli_out)), Usd.Stage.Open(str(mine))
    assert sorted(res.prims) == ["/World/Ball", "/World/Floor"]
    for path in res.prims:
        for name in ("prt:transfer", "prt:transferError"):
            a = UsdGeom.PrimvarsAPI(theirs.GetPrimAtPath(path)).GetPrimvar(name)
            b = UsdGeom.PrimvarsAPI(ours.GetPrimAtPath(path)).GetPrimvar(name)
            assert a.GetInterpolation() == b.GetInterpolation()
            assert a.GetElementSize() == b.GetElementSize()
            np.testing.assert_array_equal(np.array(a.Get()), np.array(b.Get()))


def test_threads_do_not_change_the_result():
    a = prtbake.bake(str(SPHERE_FLOOR), str(PROBE), **PY_BASE, threads=1)
    b = prtbake.bake(str(SPHERE_FLOOR), str(PROBE), **PY_BASE, threads=2)
    for k in ("transfer", "noise", "bias"):
        np.testing.assert_array_equal(a.points[k], b.points[k])


def test_progress_and_logs_reach_python(caplog, tmp_path):
    seen, records, written = [], [], []
    with caplog.at_level(logging.INFO, logger="prtbake"):
        res = prtbake.bake(str(COW), str(PROBE), **PY_BASE, progress=lambda *p: seen.append(p), log=records.append)
    assert seen and all(0 < d <= t for _, d, t in seen)
    assert {"plan", "refine", "memory"} <= {r["event"] for r in records}
    # The report is logged when the outputs are written, as the CLI logs it before writing.
    res.write(tmp_path / "out.json", log=written.append)
    assert [r["event"] for r in written if r["event"] in ("report", "wrote")] == ["report", "wrote"]
    assert written[-1]["file"] == str(tmp_path / "out.json")
    plan = [r for r in caplog.records if getattr(r, "prtbake", {}).get("event") == "plan"]
    assert plan and "plan" in plan[0].prtbake


def test_bad_input_raises_python_exceptions(tmp_path):
    with pytest.raises(FileNotFoundError) as e:
        prtbake.bake(str(tmp_path / "missing.usda"), str(PROBE))
    assert isinstance(e.value, prtbake.BakeError) and e.value.exit_code == 3
    # The CLI's message, word for word.
    r = cli("bake", tmp_path / "missing.usda", "--probe", PROBE, "-o", tmp_path / "x.json", check=False)
    assert r.returncode == 3 and str(e.value) in r.stderr
    broken = tmp_path / "broken.off"
    broken.write_text("OFF\n3 1 0\n0 0 0\n1 0 0\n")
    with pytest.raises(prtbake.InputError) as e:
        prtbake.bake(str(broken), str(PROBE))
    assert not isinstance(e.value, FileNotFoundError) and "broken.off" in str(e.value)
    nan = tmp_path / "nan.off"
    nan.write_text("OFF\n3 1 0\n0 0 0\n1 nan 0\n0 1 0\n3 0 1 2\n")
    with pytest.raises(ValueError) as e:
        prtbake.bake(str(nan), str(PROBE))
    assert isinstance(e.value, prtbake.DataError) and e.value.exit_code == 4
    r = cli("bake", nan, "--probe", PROBE, "-o", tmp_path / "nan.json", check=False)
    assert r.returncode == 4 and f"prtbake: error: {e.value}" in r.stderr
    with pytest.raises(ValueError, match="--samples"):
        prtbake.bake(str(COW), str(PROBE), samples="many")
    with pytest.raises(prtbake.UsageError, match="no-such-setting"):
        prtbake.bake(str(COW), str(PROBE), no_such_setting=1)
    with pytest.raises(prtbake.UsageError, match="bands"):
        prtbake.bake(str(COW), str(PROBE), bands=40)
    with pytest.raises(prtbake.UsageError, match="report"):
        prtbake.bake(str(COW), str(PROBE), report="r.json")
    with pytest.raises(TypeError, match="asset"):
        prtbake.bake(42, str(PROBE))
    v, f = icosphere()
    v[3, 1] = np.nan
    with pytest.raises(ValueError, match="points: row 3"):
        prtbake.Mesh(v, f)
    with pytest.raises(TypeError, match="faces"):
        prtbake.Mesh(icosphere()[0], f.astype(np.float64))
    with pytest.raises(ValueError, match="faces: row"):
        prtbake.Mesh(icosphere()[0], f + 1)
    with pytest.raises(TypeError, match="points"):
        prtbake.Mesh(np.zeros((3, 3), dtype=np.int64), f[:1])
    # An output over an input is refused by the CLI's check, nothing is written.
    res = prtbake.bake(str(COW), str(PROBE), bands=2, samples=8)
    with pytest.raises(prtbake.UsageError):
        res.write(str(COW))


@pytest.fixture
def sigint_raises():
    """Python's own SIGINT handler (KeyboardInterrupt) for the test: a runner started as a
    background job of a non-interactive shell inherits SIGINT ignored, and Python then installs no
    handler, so Ctrl-C would be lost however the module behaves."""
    old = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, old)


def test_interrupt_mid_bake_raises_keyboard_interrupt_and_writes_nothing(tmp_path, sigint_raises):
    """SIGINT, as Ctrl-C sends it, once the bake's workers report progress: KeyboardInterrupt
    before the bake ends, nothing written, and the module bakes again afterwards."""
    started, seen = threading.Event(), []

    def progress(phase, done, total):
        seen.append((phase, done, total))
        started.set()

    def ctrl_c():
        started.wait(60)
        os.kill(os.getpid(), signal.SIGINT)

    t = threading.Thread(target=ctrl_c)
    t.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            # Enough work on one thread that it is still running when the signal comes.
            prtbake.bake(str(COW), str(PROBE), bands=6, samples=8192, glossy=True, threads=1,
                         progress=progress)
    finally:
        started.set()
        t.join()
    assert seen and seen[-1][1] < seen[-1][2], "the bake ended before the interrupt"
    assert list(tmp_path.iterdir()) == []
    res = prtbake.bake(str(COW), str(PROBE), bands=2, samples=8)
    res.write(tmp_path / "after.json")
    assert (tmp_path / "after.json").is_file()


def test_interrupt_during_the_interreflection_solve_raises_promptly(tmp_path, sigint_raises):
    """SIGINT while the interreflection solve iterates (50000 fixed bounces after a short direct
    pass: tens of seconds of products): the solve reports each iteration, where the cancellation
    is polled, so KeyboardInterrupt comes mid-solve, before the last bounce, and nothing is
    written."""
    in_solve, seen = threading.Event(), []

    def progress(phase, done, total):
        seen.append((phase, done, total))
        if phase == "solve":
            in_solve.set()

    def ctrl_c():
        if in_solve.wait(120):
            os.kill(os.getpid(), signal.SIGINT)

    t = threading.Thread(target=ctrl_c)
    t.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            prtbake.bake(str(COW), str(PROBE), transfer="interreflected", bounces=50000, bands=2, samples=16,
                         threads=1, progress=progress)
    finally:
        in_solve.set()
        t.join()
    solve = [s for s in seen if s[0] == "solve"]
    assert solve, f"the solve reported no progress: {seen}"
    assert solve[-1][1] < solve[-1][2] == 50000, "the solve ended before the interrupt"
    assert list(tmp_path.iterdir()) == []
