"""Shared helpers of the usd-core tests: run prtbake, validate stages, read primvars."""
import os
import subprocess
from pathlib import Path

import pytest
from pxr import Usd, UsdGeom, UsdValidation

ROOT = Path(__file__).resolve().parents[2]
PROBE = ROOT / "tests/assets/probes/studio.exr"
WARP = ROOT / "tools/.cache/warp"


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


def validation_errors(stage):
    """Errors (not warnings) reported by every registered UsdValidation validator."""
    reg = UsdValidation.ValidationRegistry()
    ctx = UsdValidation.ValidationContext(reg.GetOrLoadAllValidators())
    errs = ctx.Validate(stage)
    return [e for e in errs if e.GetType() == UsdValidation.ValidationErrorType.Error]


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
        m = api.GetPrimvar("prt:transferMatrix")
        assert bool(m) == glossy
        if glossy:
            assert m.GetElementSize() == n2 * n2 and m.GetInterpolation() == interp
            assert len(m.Get()) == elements * n2 * n2
            out["matrix"] = m.Get()
        found[str(prim.GetPath())] = out
    assert found, "no mesh carries primvars:prt:transfer"
    return found
