"""`prtbake view` in a real browser: headless Chromium (Debian's `chromium`, WebGL2 on
SwiftShader, driven by puppeteer-core: tests/node/render_page.mjs) draws the page of a bake at two
light rotations, and the linear radiance it reads back from a float render target matches
`prtbake render --exr` of the same camera, rotation and `--aa` (the page draws at aa x the size and
averages each aa x aa block: its samples are the sub-pixel centres render traces). The page also
draws MaterialX's generated ESSL of the shipped graph (crates/prt-runtime/mtlx, MaterialX PyPI
codegen: mtlx_shader.py) on the same samples: the same bounds against render, and equal to the
page's own shader within 1e-5.

The measure, over the object's pixels: per pixel the largest channel difference relative to the
pixel's largest reference channel (floored at 5 % of the object's mean, so that a black or
negative pixel of a shadowed bake is not divided by ~0); asserted mean <= 0.5 %, max <= 2 %.

The object's pixels are those fully covered in both pictures, away from geometric edges, and not
seen at grazing angles. Why: `render` traces f64 rays, the rasteriser snaps projected vertices to
1/16 of its pixel (SwiftShader's SUBPIXEL_BITS is 4; 1/64 of an output pixel at --aa 4), so a
sample within that distance of a silhouette or a depth step can land on another surface (tens of
percent on one sample), and elsewhere the snap moves the hit over the surface by 1/cos(angle to
the view): large where the surface is seen edge-on. Edges: a 3x3 neighbourhood not fully covered
in both, or a page depth that is not locally linear (a second difference in one of four
directions above 0.2 % of the depth). Grazing: a depth slope above 20 pixel footprints per pixel
(more than 87 degrees from the view). The share of pixels kept is reported and must be most of
the object. Measured: mean ~1.3e-4, max ~0.5 % (see docs/runtime-viewer.md)."""
import json
import subprocess

import numpy as np
import OpenEXR
import pytest

from conftest import COW, PROBE, bake, node_tool, run
from mtlx_shader import essl

W, H, AA = 480, 360, 4
CAMERA = [35.0, 20.0, 1.0]
FOV = 30.0  # render's and view's default --fov
ROTATIONS = [["z:120"], ["x:-90", "z:45"]]


def read_exr(path):
    with OpenEXR.File(str(path), separate_channels=True) as f:
        ch = f.channels()
        return np.stack([np.asarray(ch[c].pixels, dtype=np.float32) for c in "RGBA"], axis=-1)


def edges_out(cov, z, tol=0.002):
    """Covered pixels whose 3x3 neighbourhood is covered and whose depth is locally linear."""
    ok = cov.copy()
    ok[0, :] = ok[-1, :] = ok[:, 0] = ok[:, -1] = False
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            ok &= np.roll(np.roll(cov, dy, 0), dx, 1)
    for dy, dx in ((0, 1), (1, 0), (1, 1), (1, -1)):
        a = np.roll(np.roll(z, dy, 0), dx, 1)
        b = np.roll(np.roll(z, -dy, 0), -dx, 1)
        ok &= np.abs(a + b - 2 * z) <= tol * np.abs(z)
    return ok


def not_grazing(z, limit=20.0):
    """Pixels whose depth slope is at most `limit` pixel footprints per pixel."""
    footprint = 2 * np.tan(np.radians(FOV / 2)) / H * np.abs(z)
    gx = (np.roll(z, -1, 1) - np.roll(z, 1, 1)) / 2
    gy = (np.roll(z, -1, 0) - np.roll(z, 1, 0)) / 2
    return np.hypot(gx, gy) <= limit * footprint


@pytest.mark.parametrize("case", ["grey3-usda", "rgb4-glb"])
def test_viewer_page_in_chromium_matches_prtbake_render(tmp_path, case):
    if case == "grey3-usda":
        baked, extra = tmp_path / "cow.usda", ["--bands", "3", "--samples", "64", "--transfer", "shadowed"]
    else:
        baked, extra = tmp_path / "cow.glb", ["--bands", "4", "--samples", "64", "--transfer", "shadowed",
                                              "--albedo", "0.9,0.6,0.3"]
    bake(COW, baked, *extra)
    if baked.suffix == ".glb":
        # `render` reads USD: the same bake (same seed, deterministic) as the reference.
        bake(COW, tmp_path / "ref.usda", *extra)
        ref_input = tmp_path / "ref.usda"
    else:
        ref_input = baked
    page_dir = tmp_path / "view"
    run("view", baked, "--probe", PROBE, "--convention", "blender", "-o", page_dir,
        "--camera", ",".join(map(str, CAMERA)), "--width", W, "--height", H)
    shots = []
    bands, rgb = (3, False) if case == "grey3-usda" else (4, True)
    materialx = essl(rgb, bands)
    for k, rot in enumerate(ROTATIONS):
        shots.append({"width": W, "height": H, "camera": CAMERA, "rotateLight": rot, "aa": AA,
                      "out": str(tmp_path / f"page{k}.f32"), "depth": str(tmp_path / f"depth{k}.f32"),
                      "materialx": materialx, "materialxOut": str(tmp_path / f"mtlx{k}.f32")})
        rot_args = [a for r in rot for a in ("--rotate-light", r)]
        run("render", ref_input, "--probe", PROBE, "--convention", "blender", "-o", tmp_path / f"ref{k}.png",
            "--exr", tmp_path / f"ref{k}.exr", "--aa", AA, "--no-labels", "--width", W, "--height", H,
            "--camera", ",".join(map(str, CAMERA)), "--background", "black", *rot_args)
    spec = tmp_path / "spec.json"
    spec.write_text(json.dumps({"page": str(page_dir / "index.html"), "shots": shots}))
    lines = [json.loads(l) for l in node_tool("render_page.mjs", spec).splitlines()]
    assert all(l["float"] for l in lines), lines  # read back from an RGBA32F target
    for k, rot in enumerate(ROTATIONS):
        ref = read_exr(tmp_path / f"ref{k}.exr")
        got = np.fromfile(shots[k]["out"], dtype="<f4").reshape(H, W, 4)
        z = np.fromfile(shots[k]["depth"], dtype="<f4").reshape(H, W, 4)[..., 0]
        cov = (ref[..., 3] == 1) & (got[..., 3] == 1)
        obj = edges_out(cov, z) & not_grazing(z)
        level = ref[..., :3].max(-1)
        rel = np.abs(got[..., :3] - ref[..., :3]).max(-1) / np.maximum(level, 0.05 * level[obj].mean())
        both = (ref[..., 3] > 0) | (got[..., 3] > 0)
        print(f"{case} rotate-light {' '.join(rot)}: {lines[k]['webgl']}; object pixels {obj.sum()} of "
              f"{cov.sum()} covered in both ({both.sum()} in either, coverage differs by "
              f"{np.abs(ref[..., 3] - got[..., 3]).sum():.2f} pixels); relative difference mean "
              f"{rel[obj].mean():.3e} max {rel[obj].max():.3e}; over every pixel covered in both: mean "
              f"{rel[cov].mean():.3e}, {(rel[cov] > 0.02).sum()} above 2 %")
        assert obj.sum() > 0.8 * cov.sum() and cov.sum() > 0.1 * W * H
        # Coverage: the silhouettes agree but for samples at the edge.
        dcov = np.abs(ref[..., 3] - got[..., 3]).sum()
        assert dcov < 0.001 * cov.sum(), dcov
        assert rel[obj].mean() <= 0.005 and rel[obj].max() <= 0.02
        # MaterialX's generated ESSL of the shipped graph, drawn by the same page: the same bounds
        # against render, and the same picture as the page's own shader (the same rasterised
        # samples, f32 sums in another order: 1e-5 of the level).
        mtlx = np.fromfile(shots[k]["materialxOut"], dtype="<f4").reshape(H, W, 4)
        rel_mx = np.abs(mtlx[..., :3] - ref[..., :3]).max(-1) / np.maximum(level, 0.05 * level[obj].mean())
        own = np.abs(mtlx[..., :3] - got[..., :3]).max(-1) / np.maximum(level, 0.05 * level[obj].mean())
        print(f"{case} rotate-light {' '.join(rot)}: MaterialX ESSL vs render: mean {rel_mx[obj].mean():.3e} "
              f"max {rel_mx[obj].max():.3e}; vs the page's shader: max {own[cov].max():.3e}")
        assert np.array_equal(mtlx[..., 3], got[..., 3])
        assert rel_mx[obj].mean() <= 0.005 and rel_mx[obj].max() <= 0.02
        assert own[cov].max() <= 1e-5
        # The picture is lit: the light rotation changes it (else the test would not test it).
        if k == 1:
            prev = np.fromfile(shots[0]["out"], dtype="<f4").reshape(H, W, 4)
            assert np.abs(prev[..., :3] - got[..., :3])[obj].mean() > 0.05 * got[..., :3][obj].mean()
