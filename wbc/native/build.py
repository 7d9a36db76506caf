"""Build wbc's compiled tick (``wbc/native/_wbc_native*.so``) against this venv.

``python wbc/native/build.py`` (or ``python -m wbc.native.build``) compiles
``wbc/native/src/*.cpp`` with the C++ compiler (``$CXX``, default ``g++``)
against the headers and libraries installed in the running interpreter's
environment: pinocchio (``libpinocchio`` / ``pin`` 3.8.0, in ``cmeel.prefix``),
boost (``cmeel-boost``), Eigen (``cmeel-eigen``), proxsuite's headers and
pybind11.  Building against the runtime environment itself (not an isolated
build environment) is what makes the ABI match: the extension links the very
``libpinocchio_default.so`` and ``libboost_python3xx.so`` that ``import
pinocchio`` loads, found through an rpath to this venv's ``cmeel.prefix/lib``
(the tick computes in pinocchio's own Python objects, read through
boost.python: ``src/pin_bridge.cpp``).

Flags: ``-O3`` for the generic x86-64 target (no ``-march``): no AVX code, so
no dirty upper vector registers to slow pinocchio's SSE code (docs/core.md),
and Eigen's 16-byte alignment, the ABI of the pinocchio wheel's explicit
template instantiations (``PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION``).

``./dev`` runs ``python wbc/native/build.py --if-stale`` on every call (a
file, not ``-m``: it needs nothing from wbc and starts in ~30 ms): it builds
when the module is missing or its stamp (a hash of the sources and headers,
the flags and pinocchio's ``config.hpp``) differs from what is there now.  A build that
failed is not retried by ``--if-stale`` until something in the stamp changes
(run it without ``--if-stale`` to retry).  ``--check`` builds nothing and exits
1 if a build is needed.  The two source files compile in parallel (2-3 min
on 2 idle cores).
"""

from __future__ import annotations

import argparse
import hashlib
import os
import shlex
import subprocess
import sys
import sysconfig
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

HERE = Path(__file__).resolve().parent
SRC = HERE / "src"
SOURCES = ["engine.cpp", "pin_bridge.cpp"]
#: the pinocchio the extension must be compiled against (ABI)
PINOCCHIO_VERSION = "3.8.0"
LOG = HERE / "build.log"
STAMP = HERE / "_wbc_native.stamp"
#: bump when the compile or link flags below change (part of the stamp)
_FLAG_VERSION = 2
FAILED = HERE / "build.failed"


def output_path() -> Path:
    return HERE / f"_wbc_native{sysconfig.get_config_var('EXT_SUFFIX')}"


def cmeel_prefix() -> Path:
    """The ``cmeel.prefix`` of the running environment (where pin, boost, Eigen
    and proxsuite put their headers and libraries)."""
    for key in ("platlib", "purelib"):
        p = Path(sysconfig.get_paths()[key]) / "cmeel.prefix"
        if (p / "include" / "pinocchio" / "config.hpp").is_file():
            return p
    raise RuntimeError("pinocchio's headers (cmeel.prefix/include/pinocchio) are not in this "
                       "environment: install the project first (pip install -e .)")


def _check_versions(prefix: Path) -> None:
    cfg = (prefix / "include" / "pinocchio" / "config.hpp").read_text()
    if f'PINOCCHIO_VERSION "{PINOCCHIO_VERSION}"' not in cfg:
        raise RuntimeError(f"pinocchio headers in {prefix} are not version {PINOCCHIO_VERSION}")
    if not (prefix / "include" / "eigen3" / "Eigen" / "Core").is_file():
        raise RuntimeError("Eigen headers missing: install cmeel-eigen (a dev dependency)")
    if not (prefix / "include" / "proxsuite" / "proxqp" / "dense" / "dense.hpp").is_file():
        raise RuntimeError("proxsuite headers missing")
    libs = prefix / "lib"
    for lib in ("libpinocchio_default.so", f"lib{boost_python()}.so"):
        if not (libs / lib).exists():
            raise RuntimeError(f"{lib} missing in {libs}")


def boost_python() -> str:
    """The boost.python library of this interpreter (``boost_python311``), which
    pinocchio's Python module links: the extension reads pinocchio's Python
    objects through it (``src/pin_bridge.cpp``)."""
    return f"boost_python{sys.version_info.major}{sys.version_info.minor}"


def flags() -> tuple[list[str], list[str]]:
    """Compile and link flags."""
    import pybind11

    prefix = cmeel_prefix()
    _check_versions(prefix)
    inc = prefix / "include"
    cflags = ["-std=c++17", "-O3", "-DNDEBUG", "-fPIC", "-fvisibility=hidden",
              "-DPINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION",
              "-DBOOST_MPL_LIMIT_LIST_SIZE=30", "-DBOOST_MPL_LIMIT_VECTOR_SIZE=30",
              f"-I{inc}", f"-I{inc / 'eigen3'}", f"-I{pybind11.get_include()}",
              f"-I{sysconfig.get_paths()['include']}", "-w"]
    lib = prefix / "lib"
    lflags = ["-shared", f"-L{lib}", f"-Wl,-rpath,{lib}", "-lpinocchio_default",
              f"-l{boost_python()}"]
    return cflags, lflags


def sources() -> list[Path]:
    """The compiled files and the headers they include."""
    return [SRC / s for s in SOURCES] + sorted(SRC.glob("*.hpp"))


def stamp() -> str:
    """What the built module depends on: sources, flags, pinocchio's config, Python."""
    h = hashlib.sha256()
    for p in sources():
        h.update(p.read_bytes())
    try:
        prefix = cmeel_prefix()
        h.update((prefix / "include" / "pinocchio" / "config.hpp").read_bytes())
        h.update(str(prefix).encode())
    except RuntimeError:
        h.update(b"no-prefix")
    h.update(os.environ.get("CXX", "g++").encode())
    h.update(repr(_FLAG_VERSION).encode())
    h.update(str(sysconfig.get_config_var("EXT_SUFFIX")).encode())
    return h.hexdigest()


def stale() -> bool:
    if not output_path().exists() or not STAMP.exists():
        return True
    return STAMP.read_text().strip() != stamp()


def build(verbose: bool = True) -> Path:
    cxx = os.environ.get("CXX", "g++")
    cflags, lflags = flags()
    st = stamp()   # of the sources as compiled (they may change while we compile)
    tmp = HERE / "build"
    tmp.mkdir(exist_ok=True)
    t0 = time.time()
    log = []

    def compile_one(name: str) -> Path:
        obj = tmp / (Path(name).stem + ".o")
        cmd = [cxx, *cflags, "-c", str(SRC / name), "-o", str(obj)]
        log.append(shlex.join(cmd))
        r = subprocess.run(cmd, capture_output=True, text=True)
        if r.returncode != 0:
            raise RuntimeError(f"compiling {name} failed:\n{r.stderr[-4000:]}")
        return obj

    with ThreadPoolExecutor(max_workers=2) as ex:
        objs = list(ex.map(compile_one, SOURCES))
    out = output_path()
    part = out.with_suffix(".partial")
    cmd = [cxx, *[str(o) for o in objs], "-o", str(part), *lflags]
    log.append(shlex.join(cmd))
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"linking failed:\n{r.stderr[-4000:]}")
    part.replace(out)
    LOG.write_text("\n".join(log) + "\n")
    STAMP.write_text(st + "\n")
    FAILED.unlink(missing_ok=True)
    if verbose:
        print(f"wbc: built {out.relative_to(HERE.parents[1])} in {time.time() - t0:.0f} s",
              file=sys.stderr)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python wbc/native/build.py", description=__doc__.split(
        "\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--if-stale", action="store_true",
                    help="build only if the module is missing or older than a source")
    ap.add_argument("--check", action="store_true",
                    help="exit 1 if a build is needed, 0 otherwise; build nothing")
    a = ap.parse_args(argv)
    if a.check:
        return 1 if stale() else 0
    if a.if_stale:
        if not stale():
            return 0
        st = stamp()
        if FAILED.exists() and FAILED.read_text().strip() == st:
            print("wbc: the native engine's last build failed (see wbc/native/build.failed.log); "
                  "retry with `python wbc/native/build.py`", file=sys.stderr)
            return 1
        print("wbc: building the native engine (wbc/native, 1-2 min) ...", file=sys.stderr)
    try:
        build()
    except RuntimeError as exc:
        print(f"wbc: the native engine could not be built: {exc}", file=sys.stderr)
        FAILED.write_text(stamp() + "\n")
        (HERE / "build.failed.log").write_text(str(exc) + "\n")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
