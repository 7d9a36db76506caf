"""Import proxsuite with the build that is fastest for a whole control tick.

``import proxsuite`` picks, on x86, its AVX-512 build if the CPU has AVX-512F,
else its AVX2 build, else the generic one, and one process can hold only one
of them (nanobind refuses to register the same types twice).  In one process
with pinocchio, the AVX builds made every later pinocchio call slower (see the
core issue's ``wbc bench tick`` notes), so wbc makes proxsuite choose its
generic build: before proxsuite is first imported, a stand-in for
``proxsuite.instructionset`` reports no AVX.  Every later ``import proxsuite``
in the process (qpsolvers' included) then gets the generic build.

``WBC_PROXSUITE_BUILD=auto`` leaves proxsuite's own choice; ``generic`` is the
default.  If proxsuite was imported before wbc, its choice stands.
"""

from __future__ import annotations

import os
import sys
import types
from types import ModuleType

ENV = "WBC_PROXSUITE_BUILD"


def prefer_generic_build() -> None:
    """Make the first ``import proxsuite`` of the process load the generic build."""
    choice = os.environ.get(ENV, "generic")
    if choice not in ("generic", "auto"):
        raise ValueError(f"{ENV} must be 'generic' or 'auto', got {choice!r}")
    if choice == "auto" or "proxsuite" in sys.modules:
        return
    stand_in = types.ModuleType("proxsuite.instructionset")
    stand_in.has_AVX512F = lambda: False  # type: ignore[attr-defined]
    stand_in.has_AVX2 = lambda: False  # type: ignore[attr-defined]
    sys.modules["proxsuite.instructionset"] = stand_in
    try:
        import proxsuite  # noqa: F401
    finally:
        if sys.modules.get("proxsuite.instructionset") is stand_in:
            del sys.modules["proxsuite.instructionset"]


def build_name() -> str:
    """Name of the proxsuite extension module loaded in this process."""
    import proxsuite

    return proxsuite._submodule.__name__.rsplit(".", 1)[-1]


def load() -> ModuleType:
    """proxsuite's ``proxqp`` module, after :func:`prefer_generic_build`."""
    prefer_generic_build()
    import proxsuite

    return proxsuite.proxqp
