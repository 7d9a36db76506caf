"""The extension is built, current, and compiled for the installed pinocchio.

``test_extension_importable`` is the one CI relies on: under ``./dev test``
the extension must have been built (``./dev`` builds it).
"""

from __future__ import annotations

import importlib.util
import shutil
import subprocess

import pinocchio as pin
import pytest

import wbc.native as native
from wbc.native import build


def test_extension_importable():
    assert native.available(), native.unavailable_reason()


def test_compiled_against_the_installed_pinocchio():
    # the ABI: the headers the module was compiled with are the runtime library's
    assert native._ext.PINOCCHIO_VERSION == pin.__version__ == build.PINOCCHIO_VERSION
    assert native._ext.EIGEN_VERSION.startswith("3.4")


def test_built_module_is_current():
    # what was built is what the sources say (./dev rebuilds when this fails)
    assert not build.stale(), "wbc/native is older than its sources: run wbc/native/build.py"


def test_links_the_venvs_pinocchio():
    spec = importlib.util.find_spec("wbc.native._wbc_native")
    ldd = shutil.which("ldd")
    if ldd is None:
        pytest.skip("no ldd")
    out = subprocess.run([ldd, spec.origin], capture_output=True, text=True).stdout
    lib = build.cmeel_prefix() / "lib"
    line = next(ln for ln in out.splitlines() if "libpinocchio_default" in ln)
    assert str(lib) in line, line


def test_no_avx_code_in_the_extension():
    # no 256/512-bit registers: nothing leaves dirty upper vector state that
    # slows pinocchio's SSE code (docs/core.md, proxsuite's AVX builds)
    objdump = shutil.which("objdump")
    if objdump is None:
        pytest.skip("no objdump")
    spec = importlib.util.find_spec("wbc.native._wbc_native")
    out = subprocess.run([objdump, "-d", "--no-show-raw-insn", spec.origin],
                         capture_output=True, text=True).stdout
    assert "%ymm" not in out and "%zmm" not in out
