"""Shared helpers of the run-time tests (glTF export, the browser viewer): run prtbake and the
Node tools of tests/node (installed by tools/test with `npm ci`), read GLB files without prtbake's
own reader."""
import json
import os
import shutil
import struct
import subprocess
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[3]
PROBE = ROOT / "tests/fixtures/assets/probes/courtyard.exr"
COW = ROOT / "tests/fixtures/assets/meshes/cow.off"
NODE_DIR = ROOT / "tests/node"


def prtbake():
    exe = os.environ.get("PRTBAKE") or str(ROOT / "target/debug/prtbake")
    if not Path(exe).is_file():
        pytest.fail(f"prtbake binary {exe} not found: build it or set PRTBAKE")
    return exe


def run(*args, check=True):
    """Runs prtbake with `args` (quiet); fails the test on a non-zero exit when `check`."""
    cmd = [prtbake(), "-q", *map(str, args)]
    r = subprocess.run(cmd, capture_output=True, text=True)
    if check and r.returncode != 0:
        pytest.fail(f"{' '.join(cmd)} -> {r.returncode}\n{r.stderr}")
    return r


def bake(asset, out, *extra):
    return run("bake", asset, "--probe", PROBE, "--convention", "blender", "-o", out, *extra)


def node_tool(script, *args):
    """Runs tests/node/SCRIPT with node; fails when node or the npm packages are missing."""
    node = shutil.which("node")
    if node is None or not (NODE_DIR / "node_modules").is_dir():
        pytest.fail("node or tests/node/node_modules missing: tools/test installs them (apt nodejs, npm ci)")
    r = subprocess.run([node, str(NODE_DIR / script), *map(str, args)], capture_output=True, text=True,
                       cwd=NODE_DIR)
    if r.returncode != 0:
        pytest.fail(f"node {script} {' '.join(map(str, args))} -> {r.returncode}\n{r.stdout}\n{r.stderr}")
    return r.stdout


def read_glb(path):
    """(JSON document, {accessor index: numpy array of shape (count, width)}) of a GLB, parsed
    here from the spec (chunk headers, buffer views, accessors), independent of prtbake."""
    b = Path(path).read_bytes()
    magic, version, total = struct.unpack_from("<4sII", b, 0)
    assert magic == b"glTF" and version == 2 and total == len(b)
    jlen, jtype = struct.unpack_from("<I4s", b, 12)
    assert jtype == b"JSON" and jlen % 4 == 0
    doc = json.loads(b[20:20 + jlen])
    blen, btype = struct.unpack_from("<I4s", b, 20 + jlen)
    assert btype == b"BIN\x00" and blen % 4 == 0
    bin_ = b[28 + jlen:28 + jlen + blen]
    widths = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}
    dtypes = {5126: np.float32, 5125: np.uint32, 5123: np.uint16}
    arrays = {}
    for i, a in enumerate(doc["accessors"]):
        v = doc["bufferViews"][a["bufferView"]]
        assert "byteStride" not in v
        dt = np.dtype(dtypes[a["componentType"]]).newbyteorder("<")
        off = v.get("byteOffset", 0) + a.get("byteOffset", 0)
        w = widths[a["type"]]
        arrays[i] = np.frombuffer(bin_, dtype=dt, count=a["count"] * w, offset=off).reshape(a["count"], w)
    return doc, arrays
