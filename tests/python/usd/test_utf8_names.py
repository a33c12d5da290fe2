"""UTF-8 prim names (USD 24+ identifiers such as `Würfel`, `立方体`): prtbake bakes such an asset,
per vertex as .usda and .usdc and per texel, and usd-core finds the transfer on the UTF-8 prims."""
import pytest
from pxr import Usd, UsdGeom, UsdShade

from conftest import bake, validation_errors

SCENE = """#usda 1.0
(
    defaultPrim = "World"
    upAxis = "Z"
)
def Xform "World"
{
    def Mesh "Würfel"
    {
        int[] faceVertexCounts = [4]
        int[] faceVertexIndices = [0, 1, 2, 3]
        point3f[] points = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)]
        texCoord2f[] primvars:st = [(0, 0), (1, 0), (1, 1), (0, 1)] (
            interpolation = "vertex"
        )
    }
    def Mesh "立方体"
    {
        int[] faceVertexCounts = [3]
        int[] faceVertexIndices = [0, 1, 2]
        point3f[] points = [(0, 0, 1), (1, 0, 1), (0, 1, 1)]
        texCoord2f[] primvars:st = [(0, 0), (1, 0), (0, 1)] (
            interpolation = "vertex"
        )
    }
}
"""
PRIMS = {"/World/Würfel": 4, "/World/立方体": 3}


@pytest.mark.parametrize("ext", ["usda", "usdc"])
def test_vertex_bake_of_utf8_prims(tmp_path, ext):
    src = tmp_path / "scene.usda"
    src.write_text(SCENE, encoding="utf-8")
    out = tmp_path / f"out.{ext}"
    bake(src, out, "--bands", "2", "--samples", "16")
    stage = Usd.Stage.Open(str(out))
    assert [(e.GetName(), e.GetMessage()) for e in validation_errors(stage)] == []
    for path, points in PRIMS.items():
        prim = stage.GetPrimAtPath(path)
        assert prim, path
        pv = UsdGeom.PrimvarsAPI(prim).GetPrimvar("prt:transfer")
        assert pv.GetInterpolation() == "vertex"
        # Grey default albedo: 4 coefficients per point, l = 0 positive on an open plane.
        t = pv.Get()
        assert len(t) == points * 4, path
        assert all(t[4 * v] > 0 for v in range(points)), path


def test_texture_bake_of_utf8_prims(tmp_path):
    src = tmp_path / "scene.usda"
    src.write_text(SCENE, encoding="utf-8")
    out = tmp_path / "tex.usda"
    bake(src, out, "--bands", "2", "--samples", "16", "--texture-size", "8x8")
    stage = Usd.Stage.Open(str(out))
    for path in PRIMS:
        prim = stage.GetPrimAtPath(path)
        mat, rel = UsdShade.MaterialBindingAPI(prim).ComputeBoundMaterial(
            materialPurpose="prtbake")
        assert mat and rel.GetName() == "material:binding:prtbake", path
        src_out = mat.GetOutput("prtbake:surface").GetConnectedSources()[0][0]
        full = UsdShade.Shader(src_out.source.GetPrim()).GetInput("full").Get()
        # The file name carries the UTF-8 prim name, and resolves.
        assert path.rsplit("/", 1)[1] in full.path and full.resolvedPath, full
