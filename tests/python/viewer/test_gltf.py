"""glTF 2.0 export (`prtbake bake -o X.glb|X.gltf`): the Khronos validator (npm gltf-validator)
reports no error and no warning, and the file, parsed here from the spec, holds exactly the
transfer of the USD output of the same bake (same inputs and seed: the bake is deterministic and
both files store the same f32 values, so equality is exact)."""
import base64
import json

import numpy as np
import pytest
from pxr import Usd, UsdGeom

from conftest import COW, bake, node_tool, read_glb, run

CUBE = """#usda 1.0
(
    defaultPrim = "World"
    upAxis = "Y"
)
def Xform "World"
{
    def Mesh "Cube"
    {
        int[] faceVertexCounts = [4, 4, 4, 4, 4, 4]
        int[] faceVertexIndices = [0, 1, 3, 2, 4, 6, 7, 5, 0, 4, 5, 1, 2, 3, 7, 6, 0, 2, 6, 4, 1, 5, 7, 3]
        point3f[] points = [(-1, -1, -1), (1, -1, -1), (-1, 1, -1), (1, 1, -1), (-1, -1, 1), (1, -1, 1), (-1, 1, 1), (1, 1, 1)]
        normal3f[] normals = [%s] (
            interpolation = "faceVarying"
        )
        texCoord2f[] primvars:st = [%s] (
            interpolation = "faceVarying"
        )
    }
}
"""


def cube_usda():
    faces = [(0, 0, -1), (0, 0, 1), (0, -1, 0), (0, 1, 0), (-1, 0, 0), (1, 0, 0)]
    normals = ", ".join(str(n) for n in faces for _ in range(4))
    st = ", ".join(str(uv) for _ in faces for uv in [(0, 0), (0.5, 0), (0.5, 0.25), (0, 0.25)])
    return CUBE % (normals, st)


def validate(*files):
    reports = [json.loads(line) for line in node_tool("validate_gltf.mjs", *files).splitlines()]
    for r in reports:
        print(json.dumps(r))
        assert r["numErrors"] == 0 and r["numWarnings"] == 0, r["messages"]
    return reports


def transfer_of(doc, arrays, prim=0):
    """Per-vertex transfer [vertex][channel][coefficient] from the _PRT_T* attributes the
    extras name."""
    ex = doc["extras"]["prtbake"]
    attrs = doc["meshes"][prim]["primitives"][0]["attributes"]
    n2 = ex["bands"] ** 2
    chans = [np.concatenate([arrays[attrs[name]] for name in names], axis=1)[:, :n2]
             for names in ex["attributes"]["transfer"]]
    return np.stack(chans, axis=1)


def usd_mesh(path):
    stage = Usd.Stage.Open(str(path))
    prim = next(p for p in stage.Traverse() if p.IsA(UsdGeom.Mesh))
    mesh, api = UsdGeom.Mesh(prim), UsdGeom.PrimvarsAPI(prim)
    pv = api.GetPrimvar("prt:transfer")
    n2 = pv.GetElementSize()
    t = np.asarray(pv.Get(), dtype=np.float32)
    t = t.reshape(-1, n2, 3).transpose(0, 2, 1) if t.ndim == 2 else t.reshape(-1, 1, n2)
    return {
        "points": np.asarray(mesh.GetPointsAttr().Get(), dtype=np.float32),
        "counts": np.asarray(mesh.GetFaceVertexCountsAttr().Get()),
        "indices": np.asarray(mesh.GetFaceVertexIndicesAttr().Get()),
        "interp": pv.GetInterpolation(),
        "transfer": t,
        "error": np.asarray(api.GetPrimvar("prt:transferError").Get(), dtype=np.float32),
        "normals": mesh.GetNormalsAttr().Get(),
    }


def test_cow_glb_and_gltf_validate_and_equal_the_usd_bake(tmp_path):
    args = ["--bands", "3", "--samples", "32", "--transfer", "shadowed"]
    for ext in ("usda", "glb", "gltf", "json"):
        bake(COW, tmp_path / f"cow.{ext}", *args)
    validate(tmp_path / "cow.glb", tmp_path / "cow.gltf")
    doc, arrays = read_glb(tmp_path / "cow.glb")
    ex = doc["extras"]["prtbake"]
    js = json.loads((tmp_path / "cow.json").read_text())
    assert (ex["format"], ex["bands"], ex["channels"], ex["kind"]) == ("prtbake-gltf-1", 3, 1, "shadowed")
    assert ex["basis"] == js["basis"] and ex["frame"] == js["frame"]
    assert ex["attributes"]["transfer"] == [["_PRT_T0", "_PRT_T1", "_PRT_T2"]]
    assert np.array_equal(np.asarray(ex["probeSh"]), np.asarray(js["probe_sh"]))
    # Z-up asset (OFF): the root node stands it up in glTF's Y-up world.
    assert ex["upAxis"] == "Z" and doc["nodes"][0]["rotation"] == pytest.approx([-0.5 ** 0.5, 0, 0, 0.5 ** 0.5])

    u = usd_mesh(tmp_path / "cow.usda")
    assert u["interp"] == "vertex"
    prim = doc["meshes"][0]["primitives"][0]
    pos = arrays[prim["attributes"]["POSITION"]]
    acc = doc["accessors"][prim["attributes"]["POSITION"]]
    assert np.array_equal(acc["min"], pos.min(axis=0)) and np.array_equal(acc["max"], pos.max(axis=0))
    # Every glTF vertex is a USD point at the same position with the same transfer and error (the
    # cow has two points at one position: matched by position and values), and every point is used.
    t, err = transfer_of(doc, arrays), arrays[prim["attributes"]["_PRT_ERROR"]][:, 0]
    at = {}
    for i, p in enumerate(u["points"]):
        at.setdefault(tuple(p), []).append(i)
    for k, p in enumerate(pos):
        match = [i for i in at[tuple(p)]
                 if np.array_equal(u["transfer"][i], t[k]) and u["error"][i] == err[k]]
        assert match, f"vertex {k}: no USD point with its position and transfer"
    assert sorted(map(tuple, pos)) == sorted(map(tuple, u["points"]))
    # The zero padding past bands² = 9 (components 1..3 of _PRT_T2).
    assert not arrays[prim["attributes"]["_PRT_T2"]][:, 1:].any()
    idx = arrays[prim["indices"]][:, 0].reshape(-1, 3)
    assert doc["accessors"][prim["indices"]]["componentType"] == 5123
    assert len(idx) == int((u["counts"] - 2).sum())
    # The glTF triangles are the USD triangles (the OFF's faces are triangles), by corner positions.
    corners = lambda tris, pts: sorted(tuple(sorted(tuple(pts[v]) for v in tri)) for tri in tris)
    assert corners(idx, pos) == corners(u["indices"].reshape(-1, 3), u["points"])
    # The .gltf holds the same buffer as a data URI.
    gl = json.loads((tmp_path / "cow.gltf").read_text())
    uri = gl["buffers"][0]["uri"]
    glb_bin = (tmp_path / "cow.glb").read_bytes()
    data = base64.b64decode(uri.split(",", 1)[1])
    assert glb_bin.endswith(data) and len(data) == doc["buffers"][0]["byteLength"]


def test_facevarying_rgb_cube_splits_vertices_and_equals_the_usd_bake(tmp_path):
    (tmp_path / "cube.usda").write_text(cube_usda())
    args = ["--bands", "2", "--samples", "16", "--albedo", "0.5,0.6,0.7"]
    bake(tmp_path / "cube.usda", tmp_path / "cube.glb", *args)
    bake(tmp_path / "cube.usda", tmp_path / "cube_prt.usda", "--flatten", *args)
    validate(tmp_path / "cube.glb")
    doc, arrays = read_glb(tmp_path / "cube.glb")
    ex = doc["extras"]["prtbake"]
    assert ex["channels"] == 3 and ex["upAxis"] == "Y" and "rotation" not in doc["nodes"][0]
    assert ex["attributes"]["transfer"] == [["_PRT_T0_R"], ["_PRT_T0_G"], ["_PRT_T0_B"]]
    mesh = doc["meshes"][0]
    assert mesh["name"] == "/World/Cube" and mesh["extras"]["prtbake"]["interpolation"] == "faceVarying"
    attrs = mesh["primitives"][0]["attributes"]
    u = usd_mesh(tmp_path / "cube_prt.usda")
    assert u["interp"] == "faceVarying"
    pos, nrm, uv = (arrays[attrs[k]] for k in ("POSITION", "NORMAL", "TEXCOORD_0"))
    # 8 points x 3 face normals: one glTF vertex per face-vertex, matched by point and normal.
    assert len(pos) == 24
    fv_normals = np.asarray(u["normals"], dtype=np.float32)
    key = {(tuple(u["points"][v]), tuple(fv_normals[k])): k for k, v in enumerate(u["indices"])}
    fv = np.array([key[(tuple(p), tuple(n))] for p, n in zip(pos, nrm)])
    assert np.array_equal(transfer_of(doc, arrays), u["transfer"][fv])
    st = [(0, 0), (0.5, 0), (0.5, 0.25), (0, 0.25)]
    assert np.array_equal(uv, np.array([(s, 1 - t) for s, t in (st[k % 4] for k in fv)], dtype=np.float32))


def test_u32_indices_past_65535_vertices(tmp_path):
    n = 260  # 67600 vertices
    lines = [f"v {i / n} {j / n} 0" for j in range(n) for i in range(n)]
    lines += [f"f {j * n + i + 1} {j * n + i + 2} {(j + 1) * n + i + 2} {(j + 1) * n + i + 1}"
              for j in range(n - 1) for i in range(n - 1)]
    (tmp_path / "grid.obj").write_text("\n".join(lines) + "\n")
    bake(tmp_path / "grid.obj", tmp_path / "grid.glb", "--bands", "1", "--transfer", "unshadowed")
    validate(tmp_path / "grid.glb")
    doc, arrays = read_glb(tmp_path / "grid.glb")
    prim = doc["meshes"][0]["primitives"][0]
    assert doc["accessors"][prim["indices"]]["componentType"] == 5125
    assert arrays[prim["indices"]].max() == n * n - 1
    # Unshadowed transfer of a flat face, 1 band: ρ/π · A_0 · y_00 = ρ / (2√π) (A_0 = π), with
    # the default albedo ρ = 0.8; f32: 1e-6 relative.
    t = arrays[prim["attributes"]["_PRT_T0"]]
    assert np.allclose(t[:, 0], 0.8 * 0.5 / np.sqrt(np.pi), rtol=1e-6) and not t[:, 1:].any()


@pytest.mark.parametrize("extra,code", [(["--bands", "5"], 2), (["--texture-size", "64"], 2)])
def test_unsupported_requests_are_refused_before_the_bake(tmp_path, extra, code):
    out = tmp_path / "cow.glb"
    r = run("bake", COW, "--probe", str(COW.parents[1] / "probes/courtyard.exr"), "--convention", "blender",
            "-o", out, *extra, check=False)
    assert r.returncode == code, r.stderr
    assert "cow.glb" in r.stderr and not out.exists()


def test_a_merged_farm_bake_writes_the_same_glb(tmp_path):
    args = ["--bands", "3", "--samples", "32"]
    for i in range(2):
        bake(COW, tmp_path / f"s{i}.prtshard", "--shard", f"{i}/2", *args)
    run("merge", tmp_path / "s0.prtshard", tmp_path / "s1.prtshard", "-o", tmp_path / "merged.glb")
    bake(COW, tmp_path / "direct.glb", *args)
    assert (tmp_path / "merged.glb").read_bytes() == (tmp_path / "direct.glb").read_bytes()
