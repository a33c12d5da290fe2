"""The bake's `mtlx` render context, end to end: bake the cow to a layer and to JSON (same
seed, so the same transfer), resolve each prim's prtbake-purpose material with usd-core, and
evaluate its MaterialX shader (the shipped library's nodegraph, through mtlx_eval.py) per
vertex on the layer's vector primvars with the light inputs the layer authored. That must be
prtbake's own CPU evaluation, the JSON's `exit_radiance` (sum_i T_i L_i in f64): within 2e-6
relative to the largest value (the layer holds f32 transfer and light). The light inputs are
the JSON's `probe_sh` (f32-rounded), the library file is the shipped one, and the texel path
reads the layer's own texture files through the UV reader."""
import json
import os
import subprocess
from pathlib import Path

import MaterialX as mx
import numpy as np
import pytest

from rt_common import MTLX_LIBRARY, ROOT
from mtlx_eval import evaluate

from pxr import Usd, UsdGeom, UsdShade  # noqa: E402

COW = ROOT / "tests/fixtures/assets/meshes/cow.off"
PROBE = ROOT / "tests/fixtures/assets/probes/courtyard.exr"


def prtbake():
    exe = os.environ.get("PRTBAKE") or str(ROOT / "target/debug/prtbake")
    if not Path(exe).is_file():
        pytest.fail(f"prtbake binary {exe} not found: build it or set PRTBAKE")
    return exe


def run_bake(asset, out, *extra):
    cmd = [prtbake(), "bake", str(asset), "--probe", str(PROBE), "--convention", "blender",
           "--samples", "16", "--seed", "3", "-q", "-o", str(out), *map(str, extra)]
    r = subprocess.run(cmd, capture_output=True, text=True)
    assert r.returncode == 0, f"{' '.join(cmd)}\n{r.stderr}"


def mtlx_shader(stage, prim_path):
    prim = stage.GetPrimAtPath(prim_path)
    mat, rel = UsdShade.MaterialBindingAPI(prim).ComputeBoundMaterial(materialPurpose="prtbake")
    assert mat and rel.GetName() == "material:binding:prtbake"
    src = mat.GetOutput("mtlx:surface").GetConnectedSources()[0][0]
    surface = UsdShade.Shader(src.source.GetPrim())
    assert surface.GetIdAttr().Get() == "ND_surface_unlit"
    t = surface.GetInput("emission_color").GetConnectedSources()[0][0]
    return prim, UsdShade.Shader(t.source.GetPrim())


@pytest.mark.parametrize("bands,albedo", [(2, None), (3, "0.8,0.5,0.3"), (4, None), (4, "0.3,0.6,0.9")])
def test_vertex_mtlx_context_is_the_cpu_dot_product(tmp_path, bands, albedo):
    extra = ["--bands", bands, "--transfer", "shadowed"] + (["--albedo", albedo] if albedo else [])
    run_bake(COW, tmp_path / "cow.usda", *extra)
    run_bake(COW, tmp_path / "cow.json", *extra)
    baked = json.loads((tmp_path / "cow.json").read_text())
    assert (tmp_path / "prt_transfer.mtlx").read_bytes() == MTLX_LIBRARY.read_bytes()

    stage = Usd.Stage.Open(str(tmp_path / "cow.usda"))
    prim, t = mtlx_shader(stage, "/Root/Mesh")
    colour = "rgb" if albedo else "grey"
    nd = f"ND_prt_transfer_vertex_{colour}_b{bands}"
    assert t.GetIdAttr().Get() == nd
    assert t.GetPrim().GetAttribute("info:mtlx:sourceAsset:subIdentifier").Get() == nd
    asset = t.GetPrim().GetAttribute("info:mtlx:sourceAsset").Get()
    assert Path(asset.resolvedPath).resolve() == (tmp_path / "prt_transfer.mtlx").resolve()

    nc = bands * bands
    light = np.array([tuple(t.GetInput(f"light{i}").Get()) for i in range(nc)], dtype=np.float64)
    probe = np.asarray(baked["probe_sh"], dtype=np.float64)[:nc]
    np.testing.assert_array_equal(light, probe.astype(np.float32).astype(np.float64))

    doc = mx.createDocument()
    mx.readFromXmlFile(doc, str(tmp_path / "prt_transfer.mtlx"))
    graph = doc.getNodeGraph("NG_" + nd[3:])
    api = UsdGeom.PrimvarsAPI(prim)
    names = {n.getInputValue("geomprop") for n in graph.getNodes("geompropvalue")}
    vectors = {n: np.asarray(api.GetPrimvar(n).Get(), dtype=np.float64) for n in names}
    want = np.asarray(baked["exit_radiance"], dtype=np.float64)
    interface = {f"light{i}": light[i] for i in range(nc)}
    points = len(want)
    assert all(len(v) == points for v in vectors.values())
    scale = np.abs(want).max()
    for p in range(0, points, max(1, points // 400)):
        have = evaluate(graph, interface, {n: v[p] for n, v in vectors.items()}, {})
        np.testing.assert_allclose(have, want[p], rtol=0, atol=2e-6 * scale)


TEXTURED = (ROOT / "tests/python/usd/test_texture_output.py").read_text().split('SCENE = """')[1].split('"""')[0]


def test_texel_mtlx_context_reads_the_layer_textures(tmp_path):
    src = tmp_path / "scene.usda"
    src.write_text(TEXTURED)
    run_bake(src, tmp_path / "out.usda", "--bands", "3", "--texture-size", "16x8")
    stage = Usd.Stage.Open(str(tmp_path / "out.usda"))
    for name in ("Floor", "Card"):
        prim, t = mtlx_shader(stage, f"/World/{name}")
        assert t.GetIdAttr().Get() == "ND_prt_transfer_texel_grey_b3"
        mat = UsdShade.MaterialBindingAPI(prim).ComputeBoundMaterial(materialPurpose="prtbake")[0]
        # The same files, in the same order, as the prtbake context's Tex<k> readers.
        texs = sorted((c for c in mat.GetPrim().GetChildren() if c.GetName().startswith("Tex")),
                      key=lambda c: int(c.GetName()[3:]))
        assert len(texs) == 3
        for j, tex in enumerate(texs):
            have = t.GetInput(f"file{j}").Get()
            want = UsdShade.Shader(tex).GetInput("file").Get()
            assert have.path == want.path and Path(have.resolvedPath).is_file()
        uv = t.GetInput("texcoord").GetConnectedSources()[0][0].source.GetPrim()
        assert UsdShade.Shader(uv).GetIdAttr().Get() == "UsdPrimvarReader_float2"
        assert UsdShade.Shader(uv).GetInput("varname").Get() == "st"
