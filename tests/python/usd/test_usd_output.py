"""prtbake's USD output read back with usd-core: validation, the primvar contract, composition,
an analytic scene, real third-party assets and bad inputs, each in both output formats (text
`.usda` and binary `.usdc`, the `fmt` fixture); and the binary layer equal to the text one."""
import math
import subprocess

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, Vt

import json

from conftest import ROOT, WARP, bake, check_primvars, layer_contents, prtbake, validation_errors


def sh_l2(n):
    """Real orthonormal SH for l <= 2 with the Condon-Shortley phase, index l(l+1)+m, written out
    in closed form (independent of prtbake's recurrence)."""
    x, y, z = n[:, 0], n[:, 1], n[:, 2]
    c1 = math.sqrt(3 / (4 * math.pi))
    c2 = 0.5 * math.sqrt(15 / math.pi)
    return np.stack([
        np.full_like(x, 0.5 / math.sqrt(math.pi)),
        -c1 * y, c1 * z, -c1 * x,
        c2 * x * y, -c2 * y * z, 0.25 * math.sqrt(5 / math.pi) * (3 * z * z - 1), -c2 * x * z,
        0.5 * c2 * (x * x - y * y),
    ], axis=1)


# Clamped-cosine band factors A_l (Ramamoorthi & Hanrahan 2001): pi, 2pi/3, pi/4.
A = np.array([math.pi] + [2 * math.pi / 3] * 3 + [math.pi / 4] * 5)


def uv_sphere(stage, path, nu=24, nv=12, normals="vertex"):
    """A unit UV sphere: quads, triangle fans at the poles. normals: vertex (smooth) or
    faceVarying (split at a seam: still smooth values, so points split only where they differ)."""
    pts = [(0, 0, 1)]
    for i in range(1, nv):
        th = math.pi * i / nv
        for j in range(nu):
            ph = 2 * math.pi * j / nu
            pts.append((math.sin(th) * math.cos(ph), math.sin(th) * math.sin(ph), math.cos(th)))
    pts.append((0, 0, -1))
    ring = lambda i, j: 1 + (i - 1) * nu + j % nu
    counts, idx = [], []
    for j in range(nu):
        counts.append(3); idx += [0, ring(1, j), ring(1, j + 1)]
    for i in range(1, nv - 1):
        for j in range(nu):
            counts.append(4); idx += [ring(i, j), ring(i + 1, j), ring(i + 1, j + 1), ring(i, j + 1)]
    last = len(pts) - 1
    for j in range(nu):
        counts.append(3); idx += [last, ring(nv - 1, j + 1), ring(nv - 1, j)]
    m = UsdGeom.Mesh.Define(stage, path)
    m.CreatePointsAttr(Vt.Vec3fArray([Gf.Vec3f(*p) for p in pts]))
    m.CreateFaceVertexCountsAttr(counts)
    m.CreateFaceVertexIndicesAttr(idx)
    m.CreateSubdivisionSchemeAttr("none")
    if normals == "vertex":
        m.CreateNormalsAttr(Vt.Vec3fArray([Gf.Vec3f(*p) for p in pts]))
        m.SetNormalsInterpolation("vertex")
    return m, np.array(pts), counts, idx


def test_sphere_unshadowed_matches_closed_form(tmp_path, fmt):
    """Unshadowed transfer of a transformed sphere with an RGB displayColor: T_lm = (rho/pi) A_l
    y_lm(n) in stage space. Tolerance 1e-5: prtbake computes it in closed form in f64 and prints
    f32 (relative rounding 6e-8); 1e-5 still catches any sign, axis or index error (values ~0.1)."""
    src = tmp_path / "sphere.usda"
    stage = Usd.Stage.CreateNew(str(src))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 0.01)
    world = UsdGeom.Xform.Define(stage, "/World")
    stage.SetDefaultPrim(world.GetPrim())
    world.AddTranslateOp().Set(Gf.Vec3d(5, -2, 1))
    world.AddRotateXYZOp().Set(Gf.Vec3f(30, 0, 60))
    m, pts, _, _ = uv_sphere(stage, "/World/Sphere")
    m.AddScaleOp().Set(Gf.Vec3f(2, 2, 2))
    rgb = (0.5, 0.25, 1.0)
    m.CreateDisplayColorAttr([Gf.Vec3f(*rgb)])
    stage.Save()

    out = tmp_path / f"sphere_prt.{fmt}"
    bake(src, out, "--transfer", "unshadowed", "--bands", "3")
    comp = Usd.Stage.Open(str(out))
    assert validation_errors(comp) == []
    got = check_primvars(comp, 3)["/World/Sphere"]
    assert got["interp"] == "vertex"
    t = np.array(got["transfer"], dtype=np.float64).reshape(len(pts), 9, 3)

    # World normals: rotate the unit-sphere normals by the prim's world transform.
    xf = UsdGeom.Xformable(comp.GetPrimAtPath("/World/Sphere")).ComputeLocalToWorldTransform(0)
    n = np.array([np.array(xf.TransformDir(Gf.Vec3d(*p))) for p in pts])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    ref = (A / math.pi) * sh_l2(n)
    for c in range(3):
        np.testing.assert_allclose(t[:, :, c], rgb[c] * ref, rtol=0, atol=1e-5)
    # The stage metadata is carried over, not applied.
    assert UsdGeom.GetStageUpAxis(comp) == "Y"
    assert UsdGeom.GetStageMetersPerUnit(comp) == 0.01
    assert "prtbake:version" in comp.GetRootLayer().customLayerData


def test_override_layer_composes_and_leaves_geometry(tmp_path, fmt):
    src = tmp_path / "src" / "scene.usda"
    src.parent.mkdir()
    stage = Usd.Stage.CreateNew(str(src))
    stage.SetDefaultPrim(UsdGeom.Xform.Define(stage, "/World").GetPrim())
    uv_sphere(stage, "/World/A")
    b, _, _, _ = uv_sphere(stage, "/World/B", normals="none")
    b.AddTranslateOp().Set(Gf.Vec3d(3, 0, 0))
    stage.Save()

    (tmp_path / "out").mkdir()
    out = tmp_path / "out" / f"scene_prt.{fmt}"
    bake(src, out, "--transfer", "shadowed", "--samples", "64", "--bands", "2")
    layer = Sdf.Layer.FindOrOpen(str(out))
    assert list(layer.subLayerPaths) == ["../src/scene.usda"]
    # Only overs: the override layer defines nothing.
    assert all(p.specifier == Sdf.SpecifierOver for p in layer.rootPrims)
    comp = Usd.Stage.Open(str(out))
    assert validation_errors(comp) == []
    got = check_primvars(comp, 2)
    assert set(got) == {"/World/A", "/World/B"}
    orig = Usd.Stage.Open(str(src))
    for p in ("/World/A", "/World/B"):
        a, o = UsdGeom.Mesh(comp.GetPrimAtPath(p)), UsdGeom.Mesh(orig.GetPrimAtPath(p))
        assert a.GetPointsAttr().Get() == o.GetPointsAttr().Get()
        assert a.GetFaceVertexIndicesAttr().Get() == o.GetFaceVertexIndicesAttr().Get()
        assert a.GetFaceVertexCountsAttr().Get() == o.GetFaceVertexCountsAttr().Get()
        ok, why = UsdGeom.Mesh.ValidateTopology(a.GetFaceVertexIndicesAttr().Get(),
                                                a.GetFaceVertexCountsAttr().Get(),
                                                len(a.GetPointsAttr().Get()))
        assert ok, why
    # Grey albedo: scalar transfer; shadowed transfer of a sphere's DC term is <= unshadowed.
    t = np.array(got["/World/A"]["transfer"]).reshape(-1, 4)
    assert np.all(t[:, 0] <= 0.8 * 0.5 / math.sqrt(math.pi) * 1.05)


def test_face_varying_normals_ngons_and_uniform_colour(tmp_path, fmt):
    """A cube with flat faceVarying normals, one face a (convex) pentagon-free hexagon split, and a
    uniform (per-face) displayColor: the output is faceVarying, one element per face-vertex."""
    src = tmp_path / "cube.usda"
    stage = Usd.Stage.CreateNew(str(src))
    stage.SetDefaultPrim(UsdGeom.Xform.Define(stage, "/Root").GetPrim())
    m = UsdGeom.Mesh.Define(stage, "/Root/Cube")
    p = [(x, y, z) for z in (-1, 1) for y in (-1, 1) for x in (-1, 1)]
    # +z face as a hexagon (two extra mid-edge points), the others quads.
    p += [(0, -1, 1), (0, 1, 1)]
    faces = [[0, 2, 3, 1], [4, 8, 5, 7, 9, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]]
    fn = [(0, 0, -1), (0, 0, 1), (0, -1, 0), (0, 1, 0), (-1, 0, 0), (1, 0, 0)]
    m.CreatePointsAttr([Gf.Vec3f(*q) for q in p])
    m.CreateFaceVertexCountsAttr([len(f) for f in faces])
    m.CreateFaceVertexIndicesAttr([i for f in faces for i in f])
    nrm = UsdGeom.PrimvarsAPI(m).CreatePrimvar("normals", Sdf.ValueTypeNames.Normal3fArray,
                                               UsdGeom.Tokens.faceVarying)
    nrm.Set([Gf.Vec3f(*fn[k]) for k, f in enumerate(faces) for _ in f])
    dc = m.CreateDisplayColorPrimvar(UsdGeom.Tokens.uniform)
    dc.Set([Gf.Vec3f(0.2 * k / 5 + 0.1, 0.5, 0.9) for k in range(6)])
    stage.Save()
    out = tmp_path / f"cube_prt.{fmt}"
    bake(src, out, "--transfer", "unshadowed", "--bands", "3", "--flatten")
    comp = Usd.Stage.Open(str(out))
    assert validation_errors(comp) == []
    got = check_primvars(comp, 3)["/Root/Cube"]
    assert got["interp"] == "faceVarying"
    assert str(UsdGeom.PrimvarsAPI(comp.GetPrimAtPath("/Root/Cube")).GetPrimvar("prt:transfer")
               .GetTypeName()) == "float3[]"
    # Every corner of a face carries that face's flat-normal unshadowed transfer.
    t = np.array(got["transfer"]).reshape(-1, 9, 3)
    k = 0
    for f, face in enumerate(faces):
        ref = (A / math.pi) * sh_l2(np.array([fn[f]], dtype=float))[0]
        for _ in face:
            np.testing.assert_allclose(t[k, :, 0], (0.2 * f / 5 + 0.1) * ref, atol=1e-5)
            k += 1
    mesh = UsdGeom.Mesh(comp.GetPrimAtPath("/Root/Cube"))
    assert mesh.GetSubdivisionSchemeAttr().Get() == "none"
    assert len(mesh.GetPointsAttr().Get()) == len(p)


@pytest.mark.parametrize("name", ["bunny.usd", "torus.usda", "rocks.usd"])
def test_round_trip_warp_assets(tmp_path, name, fmt):
    asset = WARP / name
    if not asset.is_file():
        r = subprocess.run([str(ROOT / "tools/fetch_assets_usd")], capture_output=True, text=True)
        if not asset.is_file():
            pytest.skip(f"cannot fetch the warp-lang wheel: {r.stderr.strip()[-300:]}")
    for flat in ([], ["--flatten"]):
        out = tmp_path / f"{asset.stem}{'_flat' if flat else ''}.{fmt}"
        bake(asset, out, "--transfer", "shadowed", "--samples", "16", "--bands", "2", *flat)
        comp = Usd.Stage.Open(str(out))
        assert validation_errors(comp) == []
        got = check_primvars(comp, 2)
        for v in got.values():
            assert np.all(np.isfinite(np.array(v["transfer"])))


def test_off_mesh_flattened(tmp_path, fmt):
    out = tmp_path / f"cow.{fmt}"
    bake(ROOT / "tests/fixtures/assets/meshes/cow.off", out, "--samples", "16", "--bands", "2", "--glossy",
         "--transfer", "shadowed")
    comp = Usd.Stage.Open(str(out))
    assert validation_errors(comp) == []
    got = check_primvars(comp, 2, glossy=True)
    assert list(got) == ["/Root/Mesh"]
    mesh = UsdGeom.Mesh(comp.GetPrimAtPath("/Root/Mesh"))
    assert len(mesh.GetPointsAttr().Get()) == 2904


def _bad_stage(path, points, idx):
    stage = Usd.Stage.CreateNew(str(path))
    stage.SetDefaultPrim(UsdGeom.Xform.Define(stage, "/W").GetPrim())
    m = UsdGeom.Mesh.Define(stage, "/W/M")
    if points is not None:
        m.CreatePointsAttr([Gf.Vec3f(*q) for q in points])
    m.CreateFaceVertexCountsAttr([3])
    m.CreateFaceVertexIndicesAttr(idx)
    stage.Save()


@pytest.mark.parametrize("case,code,words", [
    ("nopoints", 4, "no points"),
    ("range", 4, "out of range"),
    ("nan", 4, "not finite"),
    ("prim", 3, "no prim"),
    ("corrupt", 3, "cannot open USD stage"),
])
def test_bad_input_names_file_and_fault(tmp_path, case, code, words, fmt):
    src = tmp_path / "bad.usda"
    tri = [(0, 0, 0), (1, 0, 0), (0, 1, 0)]
    if case == "nopoints":
        _bad_stage(src, None, [0, 1, 2])
    elif case == "range":
        _bad_stage(src, tri, [0, 1, 7])
    elif case == "nan":
        _bad_stage(src, [(0, 0, 0), (float("nan"), 0, 0), (0, 1, 0)], [0, 1, 2])
    elif case == "corrupt":
        src.write_text("#usda 1.0\ndef Mesh \"M\" {\n  point3f[] points = [(0, 0\n")
    else:
        _bad_stage(src, tri, [0, 1, 2])
    out = tmp_path / f"out.{fmt}"
    extra = ["--prim", "/Nope"] if case == "prim" else []
    r = bake(src, out, *extra, check=False)
    assert r.returncode == code, r.stderr
    assert "bad.usda" in r.stderr and words in r.stderr, r.stderr
    assert not out.exists()
    assert [p.name for p in tmp_path.iterdir()] == ["bad.usda"]


def test_usdz_package_with_concave_ngon(tmp_path, fmt):
    """A usdz package (made by usd-core) holding a concave L-shaped hexagon with flat +z normals:
    ear clipping must cover the polygon without flipped triangles, so every point has the +z
    unshadowed transfer (grey albedo 0.8), per vertex."""
    from pxr import UsdUtils
    src = tmp_path / "l.usdc"
    stage = Usd.Stage.CreateNew(str(src))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    stage.SetDefaultPrim(UsdGeom.Xform.Define(stage, "/W").GetPrim())
    m = UsdGeom.Mesh.Define(stage, "/W/L")
    pts = [(0, 0, 0), (2, 0, 0), (2, 1, 0), (1, 1, 0), (1, 2, 0), (0, 2, 0)]
    m.CreatePointsAttr([Gf.Vec3f(*q) for q in pts])
    m.CreateFaceVertexCountsAttr([6])
    m.CreateFaceVertexIndicesAttr([0, 1, 2, 3, 4, 5])
    stage.Save()
    pkg = tmp_path / "l.usdz"
    assert UsdUtils.CreateNewUsdzPackage(str(src), str(pkg))
    src.unlink()
    out = tmp_path / f"l_prt.{fmt}"
    bake(pkg, out, "--transfer", "unshadowed", "--bands", "3")
    comp = Usd.Stage.Open(str(out))
    assert validation_errors(comp) == []
    got = check_primvars(comp, 3)["/W/L"]
    assert got["interp"] == "vertex"
    ref = 0.8 * (A / math.pi) * sh_l2(np.array([[0.0, 0.0, 1.0]]))[0]
    t = np.array(got["transfer"]).reshape(6, 9)
    np.testing.assert_allclose(t, np.tile(ref, (6, 1)), atol=1e-5)
    assert UsdGeom.GetStageUpAxis(comp) == "Z"


def test_instanced_prototype_shadows_and_flattens(tmp_path, fmt):
    """A native-instanced asset built with usd-core: the instances' meshes shadow the ground;
    the override layer composes cleanly with transfer on the ground only (USD lets no layer
    override instance proxies), and --flatten de-instances, giving each card its own transfer."""
    src = tmp_path / "instanced.usda"
    stage = Usd.Stage.CreateNew(str(src))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    world = UsdGeom.Xform.Define(stage, "/World")
    stage.SetDefaultPrim(world.GetPrim())
    ground = UsdGeom.Mesh.Define(stage, "/World/Ground")
    ground.CreatePointsAttr([(-4, -4, 0), (4, -4, 0), (4, 4, 0), (-4, 4, 0), (0, 0, 0)])
    ground.CreateFaceVertexCountsAttr([3, 3, 3, 3])
    ground.CreateFaceVertexIndicesAttr([4, 0, 1, 4, 1, 2, 4, 2, 3, 4, 3, 0])
    proto = stage.CreateClassPrim("/Proto")
    card = UsdGeom.Mesh.Define(stage, "/Proto/Card")
    card.CreatePointsAttr([(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0)])
    card.CreateFaceVertexCountsAttr([4])
    card.CreateFaceVertexIndicesAttr([0, 3, 2, 1])
    for name, x in [("A", 0.0), ("B", 30.0)]:
        inst = UsdGeom.Xform.Define(stage, f"/World/Card{name}")
        inst.AddTranslateOp().Set(Gf.Vec3d(x, 0, 1))
        inst.GetPrim().GetReferences().AddInternalReference(proto.GetPath())
        inst.GetPrim().SetInstanceable(True)
    stage.Save()
    assert Usd.Stage.Open(str(src)).GetPrimAtPath("/World/CardA/Card").IsInstanceProxy()

    over = tmp_path / f"over.{fmt}"
    bake(src, over, "--bands", "2", "--samples", "1024", "--transfer", "shadowed", "--albedo", "1")
    s = Usd.Stage.Open(str(over))
    assert not validation_errors(s)
    found = check_primvars(s, 2)
    assert set(found) == {"/World/Ground"}, found
    # The centre vertex (index 4) below card A: DC = Y00 (1 - F), F the form factor of the 2x2
    # card at unit height seen from below its centre (Howell B-3; card B, 30 away, adds ~4e-5).
    f = 4 / (2 * math.pi) * 2 / math.sqrt(2) * math.atan(1 / math.sqrt(2))
    t = np.asarray(found["/World/Ground"]["transfer"]).reshape(-1, 4)
    err = np.asarray(found["/World/Ground"]["error"])
    assert abs(t[4, 0] - 0.5 / math.sqrt(math.pi) * (1 - f)) < 5 * err[4] + 1e-4, (t[4], err[4])

    flat = tmp_path / f"flat.{fmt}"
    bake(src, flat, "--bands", "2", "--samples", "64", "--transfer", "shadowed", "--flatten")
    s = Usd.Stage.Open(str(flat))
    assert not validation_errors(s)
    found = check_primvars(s, 2)
    assert set(found) == {"/World/Ground", "/World/CardA/Card", "/World/CardB/Card"}, found
    assert not any(p.IsInstance() for p in s.Traverse())


def _sphere_scene(path):
    """Two UV spheres under /World (one without normals, moved), z-up, cm units."""
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    stage.SetDefaultPrim(UsdGeom.Xform.Define(stage, "/World").GetPrim())
    uv_sphere(stage, "/World/A")
    b, _, _, _ = uv_sphere(stage, "/World/Group/B", normals="none")
    b.AddTranslateOp().Set(Gf.Vec3d(3, 0, 0))
    stage.Save()


def _comparable(contents):
    """Layer contents without what differs between two runs of one bake: the wall-clock time
    (`prtbake:seconds`, the report's `timings`) and the measured peak memory (the report's
    `memory`)."""
    cld = dict(contents["/"]["customLayerData"])
    del cld["prtbake:seconds"]
    report = json.loads(cld["prtbake:report"])
    report.pop("timings")
    report.pop("memory")
    cld["prtbake:report"] = report
    return {**contents, "/": {**contents["/"], "customLayerData": cld}}


@pytest.mark.parametrize("case", ["override", "flatten", "glossy_off"])
def test_usdc_layer_equals_usda_layer(tmp_path, case):
    """The same bake written as .usda and as .usdc (and .usd): every spec, field, value, child
    and property order, customData and customLayerData entry equal, read by usd-core."""
    if case == "glossy_off":
        src = ROOT / "tests/fixtures/assets/meshes/cow.off"
        args = ["--samples", "16", "--bands", "2", "--glossy", "--transfer", "shadowed"]
    else:
        src = tmp_path / "src" / "scene.usda"
        src.parent.mkdir()
        _sphere_scene(src)
        args = ["--samples", "32", "--bands", "3", "--transfer", "interreflected",
                "--albedo", "0.9,0.5,0.2"]
        if case == "flatten":
            args.append("--flatten")
    layers = {}
    for ext in ("usda", "usdc", "usd"):
        out = tmp_path / f"out.{ext}"
        bake(src, out, *args)
        assert validation_errors(Usd.Stage.Open(str(out))) == []
        layers[ext] = _comparable(layer_contents(out))
    want = layers["usda"]
    assert len(want) > 3
    for ext in ("usdc", "usd"):
        got = layers[ext]
        assert list(got) == list(want), ext
        for path in want:
            assert got[path] == want[path], (ext, path)
    # What the comparison covers: metadata, customData, defaults of every attribute.
    assert want["/"]["customLayerData"]["prtbake:asset"] == str(src)
    prims = [p for p, f in want.items() if "primvars:prt:transfer" in f.get("properties", [])]
    assert prims
    t = want[prims[0] + ".primvars:prt:transfer"]
    assert t["customData"]["bands"] == (2 if case == "glossy_off" else 3)
    assert len(t["default"]) > 0


def test_usd_extension_writes_binary_and_unknown_extensions_are_refused(tmp_path):
    """-o X.usd and X.usdc write a crate file (magic PXR-USDC), X.usda text; any other
    extension is a usage error (exit 2) naming every accepted one, before any baking."""
    cow = ROOT / "tests/fixtures/assets/meshes/cow.off"
    for ext, magic in [("usd", b"PXR-USDC"), ("usdc", b"PXR-USDC"), ("usda", b"#usda 1.0")]:
        out = tmp_path / f"cow.{ext}"
        bake(cow, out, "--samples", "4", "--bands", "2", "--transfer", "unshadowed")
        assert out.read_bytes()[:len(magic)] == magic, ext
        comp = Usd.Stage.Open(str(out))
        assert validation_errors(comp) == []
        check_primvars(comp, 2)
    r = bake(cow, tmp_path / "cow.usdz", "--bands", "2", check=False)
    assert r.returncode == 2, r.stderr
    assert ".usda, .usdc, .usd or .json" in r.stderr, r.stderr
    assert not (tmp_path / "cow.usdz").exists()
    h = subprocess.run([prtbake(), "bake", "--help"], capture_output=True, text=True).stdout
    assert ".usdc or .usd (binary USD)" in " ".join(h.split()), h


def test_render_reads_the_binary_layer(tmp_path):
    """`prtbake render` reads a .usdc bake output as it reads the .usda one: same image."""
    cow, probe = ROOT / "tests/fixtures/assets/meshes/cow.off", ROOT / "tests/fixtures/assets/probes/studio.exr"
    pngs = []
    for ext in ("usda", "usdc"):
        out = tmp_path / f"cow.{ext}"
        bake(cow, out, "--samples", "8", "--bands", "2", "--transfer", "shadowed", "--seed", "5")
        png = tmp_path / f"{ext}.png"
        r = subprocess.run([prtbake(), "render", str(out), "--probe", str(probe), "--convention",
                            "blender", "-o", str(png), "-q"], capture_output=True, text=True)
        assert r.returncode == 0, r.stderr
        pngs.append(png.read_bytes())
    assert pngs[0] == pngs[1]
