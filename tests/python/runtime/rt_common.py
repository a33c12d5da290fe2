"""Shared helpers of the run-time tests (a module of its own, not conftest: tests/python/usd has
its conftest, and one pytest run may collect both folders): the shipped MaterialX library and
shader files, glslang."""
from pathlib import Path

import shutil

import MaterialX as mx
import pytest

ROOT = Path(__file__).resolve().parents[3]
RUNTIME = ROOT / "crates/prt-runtime"
MTLX_LIBRARY = RUNTIME / "mtlx/prt_transfer.mtlx"
SHADERS = RUNTIME / "shaders"


def standard_libraries():
    lib = mx.createDocument()
    mx.loadLibraries(mx.getDefaultDataLibraryFolders(), mx.getDefaultDataSearchPath(), lib)
    return lib


@pytest.fixture(scope="session")
def stdlib():
    return standard_libraries()


@pytest.fixture(scope="session")
def prt_library():
    doc = mx.createDocument()
    mx.readFromXmlFile(doc, str(MTLX_LIBRARY))
    return doc


def glslang():
    """glslangValidator (Debian glslang-tools, installed by tools/test)."""
    exe = shutil.which("glslangValidator")
    if exe is None:
        pytest.fail("glslangValidator not found: apt-get install glslang-tools (tools/test does)")
    return exe
