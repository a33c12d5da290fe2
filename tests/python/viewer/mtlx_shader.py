"""MaterialX's generated ESSL of the shipped prtbake graph (crates/prt-runtime/mtlx, the MaterialX
PyPI package's EsslShaderGenerator) for the page to draw: a surface_unlit material whose emission
colour is the `prt_transfer_vertex_<grey|rgb>_b<n>` node, with the public uniforms' default values
(the page sets the light inputs from the rotated probe SH)."""
import sys
from pathlib import Path

import MaterialX as mx
from MaterialX import PyMaterialXGenGlsl as mx_glsl
from MaterialX import PyMaterialXGenShader as mx_gen

ROOT = Path(__file__).resolve().parents[3]
LIBRARY = ROOT / "crates/prt-runtime/mtlx/prt_transfer.mtlx"
sys.path.insert(0, str(ROOT / "tests/python/runtime"))
from mtlx_essl import fix_geomprop_varyings  # noqa: E402  (MaterialX 1.39.5's ESSL varyings)


def essl(rgb, bands):
    """{vertex, pixel, uniforms, light} for the page's renderMaterialX."""
    lib = mx.createDocument()
    mx.loadLibraries(mx.getDefaultDataLibraryFolders(), mx.getDefaultDataSearchPath(), lib)
    doc = mx.createDocument()
    doc.importLibrary(lib)
    mx.readFromXmlFile(doc, str(LIBRARY))
    node = doc.addNode(f"prt_transfer_vertex_{'rgb' if rgb else 'grey'}_b{bands}", "PrtTransfer", "color3")
    for i in range(bands * bands):
        node.setInputValue(f"light{i}", mx.Color3(0, 0, 0))
    surf = doc.addNode("surface_unlit", "PrtSurface", "surfaceshader")
    surf.setConnectedNode("emission_color", node)
    mat = doc.addMaterialNode("PrtMaterial", surf)
    ok, msg = doc.validate()
    assert ok, msg
    gen = mx_glsl.EsslShaderGenerator.create()
    ctx = mx_gen.GenContext(gen)
    ctx.registerSourceCodeSearchPath(mx.getDefaultDataSearchPath())
    shader = gen.generate("prt_view", mat, ctx)
    vertex, pixel = fix_geomprop_varyings(shader.getSourceCode(mx_gen.VERTEX_STAGE),
                                          shader.getSourceCode(mx_gen.PIXEL_STAGE))
    uniforms = {}
    block = shader.getStage(mx_gen.PIXEL_STAGE).getUniformBlock(mx_gen.HW_PUBLIC_UNIFORMS)
    for k in range(block.size()):
        port = block[k]
        value = port.getValue()
        if value is None or port.getType().getName() not in ("float", "color3", "vector3"):
            continue
        v = value.getData()
        uniforms[port.getVariable()] = float(v) if isinstance(v, (int, float)) else [float(x) for x in v]
    return {"vertex": vertex, "pixel": pixel, "uniforms": uniforms, "light": "PrtTransfer_light"}


if __name__ == "__main__":
    import json
    print(json.dumps(essl(True, 2)["uniforms"]))
