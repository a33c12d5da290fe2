"""The shipped MaterialX library (crates/prt-runtime/mtlx/prt_transfer.mtlx) in the MaterialX
package: it loads, validates, generates GLSL, ESSL, OSL and MSL for every band count, colour
and path, and its graphs compute sum_i T_i L_i (a small interpreter over the graph,
mtlx_eval.py, against numpy on the same inputs)."""
import itertools
import math
import subprocess

import MaterialX as mx
import numpy as np
import pytest
from MaterialX import PyMaterialXGenShader as mx_gen
from MaterialX import PyMaterialXGenGlsl as mx_glsl
from MaterialX import PyMaterialXGenMsl as mx_msl
from MaterialX import PyMaterialXGenOsl as mx_osl

from rt_common import glslang, prt_library, stdlib  # noqa: F401 (fixtures)
from mtlx_essl import fix_geomprop_varyings
from mtlx_eval import evaluate

VARIANTS = [(path, colour, bands) for path, colour, bands in
            itertools.product(("vertex", "texel"), ("grey", "rgb"), (1, 2, 3, 4))]
GENERATORS = {
    "glsl": mx_glsl.GlslShaderGenerator,
    "essl": mx_glsl.EsslShaderGenerator,
    "osl": mx_osl.OslShaderGenerator,
    "msl": mx_msl.MslShaderGenerator,
}


def per_file(nc):
    return 3 if nc % 3 == 0 and nc % 4 != 0 else 4


def test_library_loads_and_validates(stdlib, prt_library):
    doc = mx.createDocument()
    doc.importLibrary(stdlib)
    doc.importLibrary(prt_library)
    ok, msg = doc.validate()
    assert ok, msg
    names = {nd.getName() for nd in prt_library.getNodeDefs()}
    assert names == {f"ND_prt_transfer_{p}_{c}_b{n}" for p, c, n in VARIANTS}
    for nd in prt_library.getNodeDefs():
        assert nd.getImplementation() is not None or prt_library.getNodeGraph("NG" + nd.getName()[2:])


def material_doc(stdlib, path, colour, bands):
    """A document with a surface material whose unlit emission is the library node, light
    inputs set to 1/(i+1) (any values: code generation only)."""
    doc = mx.createDocument()
    doc.importLibrary(stdlib)
    mx.readFromXmlFile(doc, str(MTLX_PATH))
    node = doc.addNode(f"prt_transfer_{path}_{colour}_b{bands}", "PrtTransfer", "color3")
    for i in range(bands * bands):
        node.setInputValue(f"light{i}", mx.Color3(1.0 / (i + 1), 0.5, 0.25))
    if path == "texel":
        nfiles = math.ceil(bands * bands / per_file(bands * bands)) * (3 if colour == "rgb" else 1)
        for j in range(nfiles):
            node.setInputValue(f"file{j}", f"t{j}.exr", "filename")
    surf = doc.addNode("surface_unlit", "PrtSurface", "surfaceshader")
    surf.setConnectedNode("emission_color", node)
    mat = doc.addMaterialNode("PrtMaterial", surf)
    return doc, mat


from rt_common import MTLX_LIBRARY as MTLX_PATH  # noqa: E402


@pytest.mark.parametrize("path,colour,bands", VARIANTS)
def test_codegen_every_language(stdlib, tmp_path, path, colour, bands):
    doc, mat = material_doc(stdlib, path, colour, bands)
    ok, msg = doc.validate()
    assert ok, msg
    for lang, gen_class in GENERATORS.items():
        gen = gen_class.create()
        ctx = mx_gen.GenContext(gen)
        ctx.registerSourceCodeSearchPath(mx.getDefaultDataSearchPath())
        shader = gen.generate(f"prt_{path}_{colour}_{bands}_{lang}", mat, ctx)
        assert shader is not None, lang
        stage = mx_gen.PIXEL_STAGE
        src = shader.getSourceCode(stage)
        assert len(src) > 200, lang
        if lang in ("glsl", "essl"):
            # The generated stages compile (glslang, the Khronos reference front end).
            stages = [shader.getSourceCode(mx_gen.VERTEX_STAGE), shader.getSourceCode(stage)]
            if lang == "essl":
                stages = fix_geomprop_varyings(*stages)
            for text, ext in zip(stages, ("vert", "frag")):
                f = tmp_path / f"{lang}.{ext}"
                f.write_text(text)
                r = subprocess.run([glslang(), str(f)], capture_output=True, text=True)
                assert r.returncode == 0, f"{lang} {ext}: {r.stdout}{r.stderr}"
        if path == "vertex" and lang in ("glsl", "essl", "msl"):
            # The vector primvars arrive as vertex data named after the geomprop.
            assert "prt_transfer" in shader.getSourceCode(mx_gen.VERTEX_STAGE), lang


@pytest.mark.parametrize("path,colour,bands", VARIANTS)
def test_graph_computes_the_dot_product(prt_library, path, colour, bands):
    """The interpreter on random transfer and light against sum_i T_i L_i: equal to 1e-12
    (the same float64 sums in a different order)."""
    rng = np.random.default_rng(bands * 10 + (colour == "rgb") + 7 * (path == "texel"))
    nc = bands * bands
    channels = 3 if colour == "rgb" else 1
    t = rng.normal(size=(channels, nc))
    light = rng.normal(size=(nc, 3))
    interface = {f"light{i}": light[i] for i in range(nc)}
    geomprops, images = {}, {}
    if path == "vertex":
        for c in range(channels):
            for k in range(math.ceil(nc / 4)):
                v = np.zeros(4)
                part = t[c, 4 * k:4 * k + 4]
                v[:len(part)] = part
                name = (f"prt_transferV{k}" if channels == 1 else f"prt_transfer{'RGB'[c]}{k}")
                geomprops[name] = v
    else:
        w = per_file(nc)
        nfiles = math.ceil(nc / w)
        for c in range(channels):
            for f in range(nfiles):
                j = c * nfiles + f
                interface[f"file{j}"] = f"file{j}.exr"
                images[f"file{j}.exr"] = t[c, f * w:(f + 1) * w]
    graph = prt_library.getNodeGraph(f"NG_prt_transfer_{path}_{colour}_b{bands}")
    have = evaluate(graph, interface, geomprops, images)
    want = np.array([sum(t[c if channels == 3 else 0, i] * light[i, ch] for i in range(nc))
                     for ch, c in zip(range(3), range(3))])
    np.testing.assert_allclose(have, want, rtol=0, atol=1e-12)
