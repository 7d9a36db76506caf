"""wbc: whole-body control of redundant arms for human-robot cooperative transport.

The method is that of "Obstacle Avoidance in Human-Robot Cooperative
Transportation with Force Constraint" (equations (A1)-(A32)), recast as a
strict-priority QP over joint velocities.  See ``../shared/paper/NOTES.md``.
"""

from wbc.errors import ConfigError, NoSolutionFound, WbcError
from wbc.qp.proxsuite_import import prefer_generic_build as _prefer_generic_build

# proxsuite's AVX builds slow every later pinocchio call in the process (dirty
# upper vector registers, no vzeroupper): load its generic build, before
# anything (qpsolvers, pink) imports proxsuite.  WBC_PROXSUITE_BUILD=auto opts out.
_prefer_generic_build()

__all__ = ["ConfigError", "NoSolutionFound", "WbcError"]
__version__ = "0.1.0"
