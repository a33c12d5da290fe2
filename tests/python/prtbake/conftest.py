"""Shared helpers of the prtbake Python package tests: the CLI binary (env PRTBAKE, as in
tests/python/usd) that the module's results are compared with, and the fixture paths."""
import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[3]
PROBE = ROOT / "tests/fixtures/assets/probes/studio.exr"
SPHERE_FLOOR = ROOT / "tests/fixtures/assets/meshes/sphere_over_coarse_floor.usda"
COW = ROOT / "tests/fixtures/assets/meshes/cow.off"


def prtbake_exe():
    exe = os.environ.get("PRTBAKE") or str(ROOT / "target/debug/prtbake")
    if not Path(exe).is_file():
        pytest.fail(f"prtbake binary {exe} not found: build it or set PRTBAKE")
    return exe


def cli(*args, check=True):
    cmd = [prtbake_exe(), *map(str, args)]
    r = subprocess.run(cmd, capture_output=True, text=True)
    if check and r.returncode != 0:
        pytest.fail(f"{' '.join(cmd)} -> {r.returncode}\n{r.stderr}")
    return r


def cli_project(probe, bands, *extra):
    """The coefficients `prtbake project --json` prints, (n², 3) as nested lists."""
    r = cli("--json", "project", probe, "--bands", bands, *extra)
    return json.loads(r.stdout)


def icosphere():
    t = (1 + 5 ** 0.5) / 2
    v = np.array([[-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0], [0, -1, t], [0, 1, t], [0, -1, -t],
                  [0, 1, -t], [t, 0, -1], [t, 0, 1], [-t, 0, -1], [-t, 0, 1]], dtype=np.float64)
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    f = np.array([[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4],
                  [11, 10, 2], [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8],
                  [3, 8, 9], [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]], dtype=np.int32)
    return v, f
