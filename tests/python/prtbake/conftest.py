"""Shared helpers of the prtbake Python package tests: the CLI binary (env PRTBAKE, as in
tests/python/usd) that the module's results are compared with, and the fixture paths."""
import json
import os
import subprocess
from pathlib import Path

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
