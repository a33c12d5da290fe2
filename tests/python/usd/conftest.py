"""Shared helpers of the usd-core tests: run prtbake, validate stages, read primvars."""
import os
import subprocess
from pathlib import Path

import pytest
from pxr import Sdf, Usd, UsdGeom, UsdValidation

ROOT = Path(__file__).resolve().parents[3]
PROBE = ROOT / "tests/fixtures/assets/probes/studio.exr"
WARP = ROOT / "tests/fixtures/fetched/warp"


def prtbake():
    exe = os.environ.get("PRTBAKE") or str(ROOT / "target/release/prtbake")
    if not Path(exe).is_file():
        pytest.fail(f"prtbake binary {exe} not found: build it or set PRTBAKE")
    return exe


def bake(asset, out, *extra, check=True):
    cmd = [prtbake(), "bake", str(asset), "--probe", str(PROBE), "--convention", "blender",
           "-o", str(out), "-q", *map(str, extra)]
    r = subprocess.run(cmd, capture_output=True, text=True)
    if check and r.returncode != 0:
        pytest.fail(f"{' '.join(cmd)} -> {r.returncode}\n{r.stderr}")
    return r


def mtlx_unknown_to_usd_core(e):
    """usd-core from PyPI is built without UsdMtlx: it knows neither the `mtlx` source type of
    the layer's MaterialX shaders nor MaterialX's ND_* ids (tests/python/runtime checks those
    with the MaterialX package)."""
    m = e.GetMessage()
    return ((e.GetName() == "MissingSourceTypeInRegistry" and "sourceType 'mtlx'" in m)
            or (e.GetName() == "MissingShaderIdInRegistry" and "ND_surface_unlit" in m))


def validation_errors(stage):
    """Errors (not warnings) reported by every registered UsdValidation validator, but for
    the MaterialX shaders usd-core cannot know (mtlx_unknown_to_usd_core)."""
    reg = UsdValidation.ValidationRegistry()
    ctx = UsdValidation.ValidationContext(reg.GetOrLoadAllValidators())
    errs = ctx.Validate(stage)
    return [e for e in errs if e.GetType() == UsdValidation.ValidationErrorType.Error
            and not mtlx_unknown_to_usd_core(e)]


def check_primvars(stage, bands, glossy=False):
    """Asserts the documented type, interpolation, elementSize, length and customData of the
    transfer primvars on every baked mesh; returns {prim path: primvar arrays}."""
    n2 = bands * bands
    found = {}
    for prim in stage.Traverse():
        if not prim.IsA(UsdGeom.Mesh):
            continue
        api = UsdGeom.PrimvarsAPI(prim)
        pv = api.GetPrimvar("prt:transfer")
        if not pv:
            continue
        mesh = UsdGeom.Mesh(prim)
        interp = pv.GetInterpolation()
        assert interp in ("vertex", "faceVarying")
        elements = (len(mesh.GetPointsAttr().Get()) if interp == "vertex"
                    else len(mesh.GetFaceVertexIndicesAttr().Get()))
        assert pv.GetElementSize() == n2
        assert str(pv.GetTypeName()) in ("float[]", "float3[]")
        t = pv.Get()
        assert len(t) == elements * n2
        cd = pv.GetAttr().GetCustomData()
        assert cd["bands"] == bands
        assert cd["basis"] == "real orthonormal SH, Condon-Shortley phase, index l(l+1)+m"
        assert cd["frame"] == "asset space, z polar axis"
        assert cd["kind"] in ("unshadowed", "shadowed", "interreflected")
        err = api.GetPrimvar("prt:transferError")
        assert err and str(err.GetTypeName()) == "float[]" and err.GetElementSize() == 1
        assert err.GetInterpolation() == interp and len(err.Get()) == elements
        out = {"transfer": t, "interp": interp, "error": err.Get()}
        check_vector_primvars(api, t, bands, interp, elements)
        m = api.GetPrimvar("prt:transferMatrix")
        assert bool(m) == glossy
        if glossy:
            assert m.GetElementSize() == n2 * n2 and m.GetInterpolation() == interp
            assert len(m.Get()) == elements * n2 * n2
            out["matrix"] = m.Get()
        found[str(prim.GetPath())] = out
    assert found, "no mesh carries primvars:prt:transfer"
    return found


def check_vector_primvars(api, t, bands, interp, elements):
    """The vector primvars (docs/usd-contract.md): float4[] primvars:prt_transferV<k> (grey) or
    prt_transferR|G|B<k> (RGB), coefficients 4k..4k+3 zero-padded, equal (exactly: the same
    f32s) to primvars:prt:transfer, with its interpolation and elementSize 1; no others."""
    import numpy as np
    n2 = bands * bands
    rgb = len(t) > 0 and hasattr(t[0], "__len__")
    tt = np.asarray(t, dtype=np.float32).reshape(elements, n2, 3 if rgb else 1)
    k_max = (n2 + 3) // 4
    names = [f"prt_transfer{c}{k}" for c in ("RGB" if rgb else "V") for k in range(k_max)]
    have = sorted(p.GetPrimvarName() for p in api.GetPrimvars()
                  if p.GetPrimvarName().startswith("prt_transfer"))
    assert have == sorted(names)
    for name in names:
        c = "VRGB".index(name[12]) - 1 if rgb else 0
        k = int(name[13:])
        pv = api.GetPrimvar(name)
        assert str(pv.GetTypeName()) == "float4[]" and pv.GetElementSize() == 1, name
        assert pv.GetInterpolation() == interp, name
        v = np.asarray(pv.Get(), dtype=np.float32)
        assert v.shape == (elements, 4), name
        want = np.zeros((elements, 4), dtype=np.float32)
        part = tt[:, 4 * k:4 * k + 4, c]
        want[:, :part.shape[1]] = part
        assert np.array_equal(v, want), name
        cd = pv.GetAttr().GetCustomData()
        assert cd["bands"] == bands and cd["channels"] == ("rgb" if rgb else "grey"), name


@pytest.fixture(params=["usda", "usdc"])
def fmt(request):
    """The output format (extension) a test bakes to: every output check runs on both."""
    return request.param


def _plain(v):
    """A metadata or attribute value as plain Python (Vt arrays and Gf vectors as tuples), so
    that values of a text and a binary layer compare exactly."""
    if isinstance(v, dict):
        return {k: _plain(x) for k, x in v.items()}
    if hasattr(v, "__len__") and not isinstance(v, str) and type(v).__module__.startswith("pxr"):
        return tuple(_plain(x) for x in v)
    return v


def layer_contents(path):
    """Every spec of the layer at `path` with all its fields (metadata and default values), the
    order of its children and properties, and the layer metadata: {spec path: {field: value}}."""
    layer = Sdf.Layer.FindOrOpen(str(path))
    assert layer, path
    root = layer.pseudoRoot
    out = {"/": {
        **{k: _plain(root.GetInfo(k)) for k in root.ListInfoKeys() if k != "subLayerOffsets"},
        "subLayerOffsets": [(o.offset, o.scale) for o in layer.subLayerOffsets],
        "primChildren": [p.name for p in layer.rootPrims],
    }}

    def visit(p):
        if p.IsAbsoluteRootPath():
            return
        spec = layer.GetObjectAtPath(p)
        if spec is None and p.IsTargetPath():
            # A relationship target or connection path: no spec of its own (the property's
            # targetPaths / connectionPaths carry it).
            return
        fields = {k: _plain(spec.GetInfo(k)) for k in spec.ListInfoKeys()}
        if p.IsPrimPath():
            fields["primChildren"] = [c.name for c in spec.nameChildren]
            fields["properties"] = [a.name for a in spec.properties]
        out[str(p)] = fields

    layer.Traverse(root.path, visit)
    return out
