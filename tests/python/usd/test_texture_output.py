"""Texture bakes (`prtbake bake --texture-size`) read by usd-core: the prtbake-purpose Material,
its shading network, the asset paths it names, and the OpenEXR files behind them (read with the
OpenEXR Python bindings, independent of prtbake's own reader)."""
import numpy as np
import OpenEXR
import pytest
from pxr import Sdf, Usd, UsdGeom, UsdShade

from conftest import bake, validation_errors

SCENE = """#usda 1.0
(
    defaultPrim = "World"
    metersPerUnit = 1
    upAxis = "Z"
)

def Xform "World"
{
    def Mesh "Floor" (
        prepend apiSchemas = ["MaterialBindingAPI"]
    )
    {
        int[] faceVertexCounts = [4, 4, 4, 4]
        int[] faceVertexIndices = [0, 1, 4, 3, 1, 2, 5, 4, 3, 4, 7, 6, 4, 5, 8, 7]
        point3f[] points = [(-1, -1, 0), (0, -1, 0), (1, -1, 0), (-1, 0, 0), (0, 0, 0), (1, 0, 0), (-1, 1, 0), (0, 1, 0), (1, 1, 0)]
        texCoord2f[] primvars:st = [(0, 0), (0.5, 0), (1, 0), (0, 0.5), (0.5, 0.5), (1, 0.5), (0, 1), (0.5, 1), (1, 1)] (
            interpolation = "vertex"
        )
        rel material:binding = </World/Looks/Grey>
    }

    def Mesh "Card"
    {
        int[] faceVertexCounts = [4]
        int[] faceVertexIndices = [0, 3, 2, 1]
        point3f[] points = [(-0.3, -0.3, 0.4), (0.3, -0.3, 0.4), (0.3, 0.3, 0.4), (-0.3, 0.3, 0.4)]
        texCoord2f[] primvars:st = [(0.1, 0.1), (0.9, 0.1), (0.9, 0.9), (0.1, 0.9)] (
            interpolation = "faceVarying"
        )
        int[] primvars:st:indices = [0, 3, 2, 1]
    }

    def Scope "Looks"
    {
        def Material "Grey"
        {
            token outputs:surface.connect = </World/Looks/Grey/Surface.outputs:surface>
            def Shader "Surface"
            {
                uniform token info:id = "UsdPreviewSurface"
                color3f inputs:diffuseColor = (0.5, 0.5, 0.5)
                token outputs:surface
            }
        }
    }
}
"""


def read_exr(path):
    """{channel name: float32 array of shape (height, width)} of an OpenEXR file."""
    with OpenEXR.File(str(path), separate_channels=True) as f:
        return {name: np.asarray(c.pixels, dtype=np.float32) for name, c in f.channels().items()}


@pytest.mark.parametrize("ext,flatten", [("usda", False), ("usdc", False), ("usda", True)])
def test_texture_material_resolves_to_the_baked_exrs(tmp_path, ext, flatten):
    src = tmp_path / "src" / "scene.usda"
    src.parent.mkdir()
    src.write_text(SCENE)
    out = tmp_path / f"out.{ext}"
    args = ["--bands", "3", "--samples", "64", "--transfer", "interreflected",
            "--texture-size", "32x16"]
    if flatten:
        args.append("--flatten")
    bake(src, out, *args)
    stage = Usd.Stage.Open(str(out))
    # Clean with no shader registration: the Transfer shader names its definition file.
    assert [(e.GetName(), e.GetMessage()) for e in validation_errors(stage)] == []
    for name, res_st in (("Floor", "vertex"), ("Card", "faceVarying")):
        prim = stage.GetPrimAtPath(f"/World/{name}")
        api = UsdShade.MaterialBindingAPI(prim)
        mat, rel = api.ComputeBoundMaterial(materialPurpose="prtbake")
        assert mat, name
        assert rel.GetName() == "material:binding:prtbake"
        if name == "Floor" and not flatten:
            # The asset's own look (its albedo) is untouched for every other purpose.
            assert api.ComputeBoundMaterial()[0].GetPath() == Sdf.Path("/World/Looks/Grey")
        if flatten:
            st = UsdGeom.PrimvarsAPI(prim).GetPrimvar("st")
            assert str(st.GetTypeName()) == "texCoord2f[]"
            assert st.GetInterpolation() == res_st
        sources = mat.GetOutput("prtbake:surface").GetConnectedSources()[0]
        transfer = UsdShade.Shader(sources[0].source.GetPrim())
        assert transfer.GetIdAttr().Get() == "PrtBakeTransfer"
        assert transfer.GetInput("bands").Get() == 3
        assert transfer.GetInput("kind").Get() == "interreflected"
        assert tuple(transfer.GetInput("resolution").Get()) == (32, 16)
        full = transfer.GetInput("full").Get()
        assert full.resolvedPath, full
        planes = read_exr(full.resolvedPath)
        # Grey albedo (0.5 from the material, 0.8 default on the card): 9 coefficients.
        assert set(planes) == {f"transfer.{i}" for i in range(9)} | {"error", "mask"}
        assert planes["mask"].shape == (16, 32)
        inside = planes["mask"] == 1.0
        assert inside.sum() > 0
        assert (planes["transfer.0"][inside] > 0).all()
        assert (planes["error"][inside] > 0).all()
        if name == "Floor":
            assert inside.all()
        # Every coefficient reaches the shader through a plain RGB file, in order.
        fed = {}
        for inp in transfer.GetInputs():
            if not inp.HasConnectedSource():
                continue
            s = inp.GetConnectedSources()[0][0]
            tex = UsdShade.Shader(s.source.GetPrim())
            assert tex.GetShaderId() == "UsdUVTexture"
            assert tex.GetInput("sourceColorSpace").Get() == "raw"
            f = tex.GetInput("file").Get()
            assert f.resolvedPath, f
            reader = UsdShade.Shader(tex.GetInput("st").GetConnectedSources()[0][0].source.GetPrim())
            assert reader.GetShaderId() == "UsdPrimvarReader_float2"
            assert reader.GetInput("varname").Get() == "st"
            fed[inp.GetBaseName()] = read_exr(f.resolvedPath)[s.sourceName.upper()]
        assert sorted(fed) == sorted(f"transfer{i}" for i in range(9))
        for i in range(9):
            np.testing.assert_array_equal(fed[f"transfer{i}"], planes[f"transfer.{i}"])
