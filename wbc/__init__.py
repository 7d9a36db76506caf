"""wbc: whole-body control of redundant arms for human-robot cooperative transport.

The method is that of "Obstacle Avoidance in Human-Robot Cooperative
Transportation with Force Constraint" (equations (A1)-(A32)), recast as a
strict-priority QP over joint velocities.  See ``../shared/paper/NOTES.md``.
"""

from wbc.errors import ConfigError, NoSolutionFound, WbcError

__all__ = ["ConfigError", "NoSolutionFound", "WbcError"]
__version__ = "0.1.0"
