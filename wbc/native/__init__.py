"""wbc's compiled tick: the whole of :meth:`wbc.stack.Stack.solve` in C++.

The Python stack (:mod:`wbc.stack`, :mod:`wbc.tasks`, :mod:`wbc.limits`,
:mod:`wbc.qp`) is the reference and the default.  :class:`NativeEngine` runs
the same tick in one call of a small C++ extension (``src/engine.cpp``):
pinocchio's C++ API for the kinematics (``computeJointJacobians`` +
``updateFramePlacements``, ``log6``/``Jlog6``, frame Jacobians), the task rows
of (A17-A23), β (A29), the joint limits and the strict-priority solve of
:mod:`wbc.qp.hierarchy` with proxsuite's C++ dense API (QPs created once per
level and structure, updated and warm-started every tick).  It agrees with the
Python tick to rounding (``tests/native``).

Select it with ``solver: {engine: native}`` in a stack YAML, or
``stack.use_engine("native")``.  What it supports: pose, posture and
repulsion tasks (any levels and weights, ``beta`` / ``1 - beta``), joint
position and velocity limits, the ``proxsuite`` backend.  Not supported (a
clear error when selected): the collision damper and the qpsolvers backends.

Differences from the Python engine a caller can see:

* ``stack.robot`` (the Python pinocchio model) is not updated by a native
  tick; the engine keeps its own copy of the model (handed over once with
  ``pin.Model.saveToString``).
* The task objects stay the interface: ``pose.set_target`` / ``set_offset``
  and the posture ``reference`` (reassigned or edited in place) are read every
  tick.  Gains, thresholds and limits are read when the engine is built (call
  ``stack.use_engine("native")`` again after changing them).
* ``stack.solver.info`` and ``RepulsionTask.last`` are not filled.

The extension is built by ``./dev`` (``python wbc/native/build.py``) against
the venv's own pin 3.8.0; :func:`available` says whether it is importable.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
import pinocchio  # noqa: F401 - loads libpinocchio before the extension does

if TYPE_CHECKING:
    from wbc.robot.capsules import ClosestPair
    from wbc.stack import Stack

try:
    from wbc.native import _wbc_native as _ext
    _IMPORT_ERROR: str | None = None
except ImportError as exc:  # not built (or built against another environment)
    _ext = None
    _IMPORT_ERROR = str(exc)


class NativeUnavailable(RuntimeError):
    """The compiled extension is not importable, or the stack uses a feature it lacks."""


def available() -> bool:
    """True when the compiled extension is importable."""
    return _ext is not None


def unavailable_reason() -> str:
    """Why :func:`available` is False (empty when it is True)."""
    if _ext is not None:
        return ""
    from pathlib import Path

    here = Path(__file__).resolve().parent
    if any(here.glob("_wbc_native*.so")):
        what = f"is built but not importable ({_IMPORT_ERROR}); rebuild it"
    else:
        what = "is not built (no wbc/native/_wbc_native*.so); build it"
    return f"wbc's native extension {what} with `.venv/bin/python wbc/native/build.py` " \
           "(./dev does this)"


_WEIGHT_KIND = {"beta": 1, "1 - beta": 2}


def _add_pose(ne: NativeEngine, eng, t, kind: int, value: float, links: list[str]) -> str:
    if t.axes != "local" or t.rows is not None:
        return "a pose task compiles with local axes and no mask only"
    i = eng.add_pose(int(t.frame_id), np.asarray(t.gain, float), t.row_weight, kind, value)
    eng.watch_pose(i, t)
    ne._poses.append((i, t))
    return ""


def _add_posture(ne: NativeEngine, eng, t, kind: int, value: float, links: list[str]) -> str:
    ref = np.ascontiguousarray(t.reference, dtype=float)
    i = eng.add_posture([int(j) for j in t.index], np.asarray(t.gain, float), ref, kind, value)
    eng.watch_posture(i, t)
    ne._postures.append((i, t))
    return ""


def _add_repulsion(ne: NativeEngine, eng, t, kind: int, value: float, links: list[str]) -> str:
    ok = [] if t.links is None else [int(n in t.links) for n in links]
    eng.add_repulsion(t.L_min, t.L_max, t.v_max, t.mode, t.rank_threshold, ok, kind, value)
    return ""


#: registered task type -> hook adding it to the compiled engine ("" or why not)
_TASK_HOOKS = {"pose": _add_pose, "posture": _add_posture, "repulsion": _add_repulsion}


class NativeEngine:
    """The compiled tick of one :class:`~wbc.stack.Stack` (see the module docstring).

    Built from the stack's own task, limit and solver objects; ``solve`` has
    the signature and the results of :meth:`Stack.solve`.
    """

    def __init__(self, stack: Stack) -> None:
        if _ext is None:
            raise NativeUnavailable(unavailable_reason())
        from wbc.limits import JointPositionLimit, JointVelocityLimit
        from wbc.tasks import PoseTask, PostureTask
        from wbc.tasks.registry import type_of

        robot = stack.robot
        solver = stack.solver
        if solver.backend_name != "proxsuite":
            raise NativeUnavailable(f"the native engine solves with proxsuite only, not "
                                    f"{solver.backend_name!r}")
        eng = _ext.Engine(robot.model.saveToString(), stack.dt)
        if eng.nv != robot.nv:  # pragma: no cover - a broken model hand-over
            raise NativeUnavailable("the model handed to the native engine differs")
        st = solver.backend.settings
        eng.set_solver(solver.regularization, solver.min_norm, solver.rank_tol,
                       float(st.get("eps_abs", 1e-9)), float(st.get("eps_rel", 0.0)),
                       int(st.get("max_iter", 200)), solver.free_curvature)
        eng.set_joint_names(list(robot.joint_names))
        caps = robot.capsules
        links = list(caps.link_names)
        eng.set_links(links)
        eng.set_capsules([int(f) for f in caps.frame_ids], [int(i) for i in caps.capsule_link],
                         np.asarray(caps.a_local, float).reshape(-1, 3),
                         np.asarray(caps.b_local, float).reshape(-1, 3),
                         np.asarray(caps.radius, float))
        self._poses: list[tuple[int, PoseTask]] = []
        self._postures: list[tuple[int, PostureTask]] = []
        # the task dispatch: through the registry, by the task's registered type
        # (an unregistered subclass is not its parent's type); the engine's beta
        # comes from its first repulsion task, so the stack's blend must be that
        if robot.nq != robot.nv or len(robot.joint_names) != robot.nv:
            raise NativeUnavailable("the native engine takes robots whose joints are all "
                                    "1-DOF with nq = nv (no continuous joint, no floating base)")
        reps = [t for t in stack.tasks if type_of(t) == "repulsion"]
        blend = stack.blend
        if (blend is None and reps) or (blend is not None and (
                not reps or blend.sources != [reps[0]])):
            raise NativeUnavailable("the native engine reads beta from the stack's first "
                                    "repulsion task only; this stack's blend is "
                                    f"{blend.names if blend is not None else None}")
        for lv in stack.levels:
            eng.new_level()
            for wt in lv:
                t = wt.task
                kind = _WEIGHT_KIND.get(wt.weight, 0) if isinstance(wt.weight, str) else 0
                value = 0.0 if kind else float(wt.weight)
                add = _TASK_HOOKS.get(type_of(t) or "")
                why = add(self, eng, t, kind, value, links) if add is not None else \
                    f"type {t.type_name or type(t).__name__!r} is not compiled"
                if why:
                    raise NativeUnavailable(f"the native engine cannot run task {t.name!r}: "
                                            f"{why}; use the python engine")
        order = []
        q_min = q_max = v_max = None
        for lim in stack.limits:
            if isinstance(lim, JointPositionLimit):
                if q_min is not None:
                    raise NativeUnavailable("the native engine takes one joint_position limit")
                q_min, q_max = lim.q_min, lim.q_max
                order.append(0)
            elif isinstance(lim, JointVelocityLimit):
                if v_max is not None:
                    raise NativeUnavailable("the native engine takes one joint_velocity limit")
                v_max = lim.v_max
                order.append(1)
            else:
                raise NativeUnavailable(f"the native engine does not support the "
                                        f"{lim.name!r} constraint")
        eng.set_limits(q_min, q_max, v_max)
        eng.set_limit_order(order)
        eng.set_needs_higher(bool(stack._needs_higher))
        self._eng = eng
        self._solve = eng.solve
        self.stack = stack

    # ---------------------------------------------------------------- state
    @property
    def beta(self) -> float:
        """β of the last tick (A29)."""
        return self._eng.beta

    @property
    def warnings(self) -> list[str]:
        """The last tick's limit warnings (joints beyond their position limits)."""
        return self._eng.warnings

    @property
    def timings(self) -> tuple[float, float, float, float]:
        """The last tick's steps inside C++ (µs): kinematics, β + limits, task
        rows, the levels' solve."""
        return tuple(self._eng.timings)

    @property
    def skipped(self) -> list[tuple[int, str]]:
        """(level, reason) of the levels the QP backend could not solve last tick."""
        return self._eng.skipped

    def set_dt(self, dt: float) -> None:
        self._eng.set_dt(float(dt))

    def reset(self) -> None:
        """Forget the QP warm starts: the next tick starts cold, as a new stack."""
        self._eng.reset()

    # ---------------------------------------------------------------- ticks
    def solve(self, q: np.ndarray, pairs: Sequence[ClosestPair] = (),
              q_ref: np.ndarray | None = None) -> np.ndarray:
        """:meth:`Stack.solve` natively: ``q'`` (rad/s) at ``q`` (rad) and the
        closest pairs; raises ``ValueError`` on a bad ``q`` and
        :class:`~wbc.errors.NoSolutionFound` when a level cannot be solved.

        Before the tick the engine reads the task objects (in C++): a new pose
        target (``PoseTask.target`` after ``set_target``; on the first tick
        without one, the current EE pose becomes it, as in Python), the offset
        and target-velocity arrays (held and read in place), a reassigned
        posture ``reference``."""
        return self._solve(q, pairs, q_ref)

    def solve_points(self, q: np.ndarray, points: np.ndarray, per: str = "link",
                     max_distance: float = np.inf, max_pairs: int | None = None,
                     q_ref: np.ndarray | None = None) -> np.ndarray:
        """The tick with the closest pairs computed natively from obstacle points
        (world, m): the same pairs as ``robot.capsules.closest_pairs(points, per,
        max_distance)[:max_pairs]``, the same command as :meth:`solve` with them."""
        if per not in ("link", "capsule"):
            raise ValueError(f"per must be 'link' or 'capsule', got {per!r}")
        pts = np.ascontiguousarray(points, dtype=float).reshape(-1, 3)
        return self._eng.solve_points(q, pts, per == "link", float(max_distance),
                                      -1 if max_pairs is None else int(max_pairs), q_ref)
