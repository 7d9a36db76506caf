"""wbc: whole-body control of redundant robots, after "Obstacle Avoidance in
Human-Robot Cooperative Transportation with Force Constraint" (equations
(A1)-(A32)), recast as a strict-priority QP over joint velocities.  See
``../shared/paper/NOTES.md``.

What a user composes with, all from ``import wbc``:

- robots: :func:`load_robot`, :class:`RobotModel`;
- stacks: :func:`load_stack` (a YAML), :class:`Stack` (in Python),
  :class:`WeightedTask`, :class:`Command`, :func:`build_stack`;
- tasks (:mod:`wbc.tasks`): :class:`PoseTask`, :class:`PositionTask`,
  :class:`OrientationTask`, :class:`RelativePoseTask`, :class:`ComTask`,
  :class:`PostureTask`, :class:`DampingTask`, :class:`RepulsionTask`,
  :class:`SelfCollisionTask`, the base :class:`Task` and its config
  :class:`TaskConfig`, :func:`register_task`, :class:`Blend`;
- limits (:mod:`wbc.limits`): :class:`JointPositionLimit`,
  :class:`JointVelocityLimit`, :class:`JointAccelerationLimit`,
  :class:`CollisionDamper`, the base :class:`Limit`;
- errors: :class:`ConfigError`, :class:`NoSolutionFound`, :class:`WbcError`.

They are imported on first use, so ``import wbc`` stays light.
"""

from __future__ import annotations

import importlib
from typing import Any

from wbc.errors import ConfigError, NoSolutionFound, WbcError
from wbc.qp.proxsuite_import import prefer_generic_build as _prefer_generic_build

# proxsuite's AVX builds slow every later pinocchio call in the process (dirty
# upper vector registers, no vzeroupper): load its generic build, before
# anything (qpsolvers, pink) imports proxsuite.  WBC_PROXSUITE_BUILD=auto opts out.
_prefer_generic_build()

#: public name -> the module that defines it
_LAZY = {
    **dict.fromkeys(["load_robot", "RobotModel"], "wbc.robot.model"),
    **dict.fromkeys(["load_stack", "build_stack", "Stack", "WeightedTask", "Command"],
                    "wbc.stack"),
    **dict.fromkeys(["Task", "TaskConfig", "TickContext", "Blend", "register_task", "PoseTask",
                     "PositionTask", "OrientationTask", "RelativePoseTask", "ComTask",
                     "PostureTask", "DampingTask", "RepulsionTask", "SelfCollisionTask"],
                    "wbc.tasks"),
    **dict.fromkeys(["Limit", "JointPositionLimit", "JointVelocityLimit",
                     "JointAccelerationLimit", "CollisionDamper"], "wbc.limits"),
}

__all__ = ["ConfigError", "NoSolutionFound", "WbcError", *sorted(_LAZY)]
__version__ = "0.1.0"


def __getattr__(name: str) -> Any:
    mod = _LAZY.get(name)
    if mod is None:
        raise AttributeError(f"module 'wbc' has no attribute {name!r}")
    value = getattr(importlib.import_module(mod), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))
