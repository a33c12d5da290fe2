"""Rebakes of a baked asset read by usd-core: whatever an earlier bake authored (primvars,
materials, texture readers, bindings) is replaced or blocked by the new layer, never mixed with
what the new bake writes. The oracle of "exactly the new bake's data" is a fresh bake of the
original asset with the same settings: same seed, same meshes, so the same values."""
import json
import os
import subprocess

import pytest
from pxr import Sdf, Usd, UsdGeom, UsdShade

from conftest import PROBE, bake, prtbake

SCENE = """#usda 1.0
(
    defaultPrim = "World"
    metersPerUnit = 1
    upAxis = "Z"
)

def Xform "World"
{
    def Mesh "Floor"
    {
        int[] faceVertexCounts = [4, 4, 4, 4]
        int[] faceVertexIndices = [0, 1, 4, 3, 1, 2, 5, 4, 3, 4, 7, 6, 4, 5, 8, 7]
        point3f[] points = [(-1, -1, 0), (0, -1, 0), (1, -1, 0), (-1, 0, 0), (0, 0, 0), (1, 0, 0), (-1, 1, 0), (0, 1, 0), (1, 1, 0)]
        texCoord2f[] primvars:st = [(0, 0), (0.5, 0), (1, 0), (0, 0.5), (0.5, 0.5), (1, 0.5), (0, 1), (0.5, 1), (1, 1)] (
            interpolation = "vertex"
        )
    }

    def Mesh "Card"
    {
        int[] faceVertexCounts = [4]
        int[] faceVertexIndices = [0, 3, 2, 1]
        point3f[] points = [(-0.3, -0.3, 0.4), (0.3, -0.3, 0.4), (0.3, 0.3, 0.4), (-0.3, 0.3, 0.4)]
        texCoord2f[] primvars:st = [(0.1, 0.1), (0.9, 0.1), (0.9, 0.9), (0.1, 0.9)] (
            interpolation = "vertex"
        )
    }
}
"""

MESHES = ("/World/Floor", "/World/Card")


def scene(tmp_path):
    src = tmp_path / "src" / "scene.usda"
    src.parent.mkdir()
    src.write_text(SCENE)
    return src


def bake_logged(asset, out, *extra):
    """Bakes with --json; returns the files the bake reported written and its `replaced` event."""
    cmd = [prtbake(), "--json", "bake", str(asset), "--probe", str(PROBE), "--convention",
           "blender", "-o", str(out), *map(str, extra)]
    r = subprocess.run(cmd, capture_output=True, text=True)
    assert r.returncode == 0, f"{' '.join(cmd)} -> {r.returncode}\n{r.stderr}"
    lines = [json.loads(x) for x in r.stderr.splitlines() if x.startswith("{")]
    wrote = {os.path.realpath(x["file"]) for x in lines if x["event"] == "wrote"}
    replaced = [x for x in lines if x["event"] == "replaced"]
    return wrote, replaced


def prt_view(stage):
    """What a consumer of the contract sees: per prim, every `primvars:prt:*` attribute with a
    value (type, value, elementSize, interpolation, customData) and the prtbake binding's
    targets; every active prim under a `PrtBakeMaterials` scope with its properties that have a
    value or connections. Asset values are left out (the file names carry each output's name);
    `assets` collects them, resolved."""
    view, assets = {}, []
    for prim in stage.Traverse():
        path = str(prim.GetPath())
        shading = "/PrtBakeMaterials" in path
        props = {}
        for a in prim.GetAttributes():
            name = a.GetName()
            if not (shading or name.startswith("primvars:prt:")):
                continue
            v = a.Get()
            conns = [str(c) for c in a.GetConnections()]
            if v is None and not conns:
                continue
            if isinstance(v, Sdf.AssetPath):
                assets.append(v)
                v = "<asset>"
            elif hasattr(v, "__len__") and not isinstance(v, str):
                v = [tuple(x) if hasattr(x, "__len__") else x for x in v]
            props[name] = (str(a.GetTypeName()), v, a.GetMetadata("elementSize"),
                           a.GetMetadata("interpolation"), dict(a.GetCustomData()), conns)
        rel = prim.GetRelationship("material:binding:prtbake")
        if rel and rel.GetTargets():
            props["material:binding:prtbake"] = [str(t) for t in rel.GetTargets()]
        if props or shading:
            view[path] = props
    return view, assets


def assert_new_files(assets, wrote):
    assert assets
    for a in assets:
        assert a.resolvedPath, a
        assert os.path.realpath(a.resolvedPath) in wrote, (a, sorted(wrote))


def test_issue_reproduction_rebake_at_fewer_bands_blocks_the_old_matrix(tmp_path, fmt):
    """Bake --bands 4 --glossy --flatten, rebake that at 3 bands without --glossy: the old
    4-band transferMatrix is not visible beside the new 3-band transfer."""
    src = scene(tmp_path)
    first = tmp_path / f"first.{fmt}"
    bake(src, first, "--bands", "4", "--glossy", "--flatten", "--samples", "16")
    second = tmp_path / f"second.{fmt}"
    _, replaced = bake_logged(first, second, "--bands", "3", "--samples", "16")
    stage = Usd.Stage.Open(str(second))
    for path in MESHES:
        prim = stage.GetPrimAtPath(path)
        m = prim.GetAttribute("primvars:prt:transferMatrix")
        assert m.Get() is None and not m.HasAuthoredValue() and not m.HasValue(), path
        assert UsdGeom.PrimvarsAPI(prim).GetPrimvar("prt:transferMatrix").ComputeFlattened() is None
        t = UsdGeom.PrimvarsAPI(prim).GetPrimvar("prt:transfer")
        assert t.GetElementSize() == 9
        assert t.GetAttr().GetCustomData()["bands"] == 3
        assert len(t.Get()) == 9 * len(UsdGeom.Mesh(prim).GetPointsAttr().Get())
    # The plan says what was replaced: every earlier primvar of both prims.
    assert len(replaced) == 1
    prims = {p["prim"]: p["names"] for p in replaced[0]["replaced"]["prims"]}
    for path in MESHES:
        assert "primvars:prt:transferMatrix" in prims[path], prims


def test_grey_texture_rebake_of_an_rgb_texture_bake_shows_only_the_new_network(tmp_path, fmt):
    """An RGB texture bake (3 channels: more files and inputs) rebaked grey: the composed
    network is the fresh grey bake's, every file it names was written by the rebake."""
    src = scene(tmp_path)
    common = ["--bands", "3", "--samples", "16", "--transfer", "interreflected",
              "--texture-size", "16"]
    first = tmp_path / f"first.{fmt}"
    bake(src, first, *common, "--albedo", "0.8,0.4,0.2")
    first_view, _ = prt_view(Usd.Stage.Open(str(first)))
    second = tmp_path / f"second.{fmt}"
    wrote, _ = bake_logged(first, second, *common, "--albedo", "0.5")
    fresh = tmp_path / f"fresh.{fmt}"
    bake(src, fresh, *common, "--albedo", "0.5")

    got, assets = prt_view(Usd.Stage.Open(str(second)))
    want, _ = prt_view(Usd.Stage.Open(str(fresh)))
    mat = "/World/PrtBakeMaterials/PrtTransfer_Floor"
    # The RGB bake had more readers than the grey one: the rebake must hide the extra ones.
    readers = lambda v: sorted(p for p in v if p.startswith(mat + "/Tex"))
    assert len(readers(first_view)) > len(readers(want)) > 0
    assert readers(got) == readers(want)
    assert sorted(got[mat + "/Transfer"]) == sorted(want[mat + "/Transfer"])
    assert got == want
    assert_new_files(assets, wrote)
    stage = Usd.Stage.Open(str(second))
    for path in MESHES:
        m, rel = UsdShade.MaterialBindingAPI(stage.GetPrimAtPath(path)).ComputeBoundMaterial(
            materialPurpose="prtbake")
        assert rel.GetName() == "material:binding:prtbake"
        transfer = UsdShade.Shader(
            m.GetOutput("prtbake:surface").GetConnectedSources()[0][0].source.GetPrim())
        for inp in transfer.GetInputs():
            for s in inp.GetConnectedSources()[0]:
                assert s.source.GetPrim().IsActive(), (inp.GetFullName(), s.source.GetPath())


def test_override_on_override_rebake_composes_to_the_second_bake_only(tmp_path, fmt):
    """A glossy 4-band texture bake as an override layer, rebaked (override of the override) at
    3 bands per vertex: the composed stage equals a fresh 3-band bake of the asset: no old
    matrix, no old texture material (only the mtlx context of the new per-vertex bake)."""
    src = scene(tmp_path)
    first = tmp_path / f"first.{fmt}"
    bake(src, first, "--bands", "4", "--glossy", "--samples", "16", "--texture-size", "16")
    second = tmp_path / f"second.{fmt}"
    bake(first, second, "--bands", "3", "--samples", "16")
    fresh = tmp_path / f"fresh.{fmt}"
    bake(src, fresh, "--bands", "3", "--samples", "16")
    got, assets = prt_view(Usd.Stage.Open(str(second)))
    want, _ = prt_view(Usd.Stage.Open(str(fresh)))
    assert got == want
    # The only file the rebake names is the MaterialX library of its mtlx render context,
    # beside the layer (no texture of the first bake).
    assert {os.path.realpath(a.resolvedPath) for a in assets} == {
        os.path.realpath(tmp_path / "prt_transfer.mtlx")}
    assert sorted(k for k in want if "/PrtBakeMaterials" not in k) == sorted(MESHES)
