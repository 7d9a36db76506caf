"""wbc's compiled tick: the whole of :meth:`wbc.stack.Stack.solve` in C++.

The Python stack (:mod:`wbc.stack`, :mod:`wbc.tasks`, :mod:`wbc.limits`,
:mod:`wbc.qp`) is the reference.  :class:`NativeEngine` runs the same tick in
one call of a small C++ extension (``src/``): pinocchio's C++ API for the
kinematics, in the stack's own ``pin.Model`` / ``pin.Data`` (``stack.robot``
stays current), on any robot pinocchio builds (a free-flyer, continuous
joints: ``q`` has ``nq`` values, the position limits hold on the bounded 1-DOF
joints as :meth:`RobotModel.dof_positions` says); β (A29); a C++ twin of every
library task type (``src/tasks.hpp``: pose A17-A18 in local or world axes with
its mask, position, orientation, com, relative_pose, posture A22-A23 on any
joints, damping, repulsion A19-A21, self_collision) and of every built-in limit (joint
position, velocity, acceleration with braking, the collision damper;
``src/limits.hpp``); the strict-priority solve of :mod:`wbc.qp.hierarchy`
(``src/hierarchy.hpp``) with proxsuite's C++ dense API, or the stack's own
qpsolvers backend (osqp, daqp, ...) called back in Python level by level.  It
agrees with the Python tick to rounding (``tests/native``).

Any other task (a plugin's type, a task defined in a test, an unregistered
subclass) and any other limit runs *inside* the native tick
through a callback: its own ``compute_rows(robot, ctx)`` (``row_weight`` and
``gram`` read after it) or ``box`` / ``rows`` is called with the stack's
``RobotModel`` (every frame placed when the stack holds a callback) and a
:class:`~wbc.tasks.base.TickContext` (the tick's ``dt``, ``pairs``, ``beta``,
``q_ref``, and the levels above's ``higher_jacobian`` when the stack needs
it); so is the stack's :class:`~wbc.tasks.blend.Blend` when β does not come
from its first repulsion task alone (a self-collision source: the Python task
computes its distance).  No stack falls back whole: ``callbacks``
names what runs in Python.

It is the default wherever the extension is built: ``solver: {engine: auto}``
(the default) runs it, and the Python engine when the extension is missing
(a warning, once per process and reason, says why); ``engine: native``
insists (a ``ConfigError`` when it cannot), ``engine: python`` selects the
reference.  ``stack.engine`` and every ``Command.engine`` say which ran.

What a caller can see of it:

* ``stack.robot`` is current after a native tick (the kinematics are computed
  in its ``pin.Data``: the joints' placements and Jacobians, and the frames
  the tick reads: the EE's, the capsules', the tasks'; every frame with a
  callback); ``stack.update(q)`` computes them without a tick and places every
  frame (``robot.update(q)``), and the tick right after at the same ``q``
  reuses them (one forward kinematics for a loop that reads the EE pose, then
  steps).
* The task and limit objects stay the interface, read before every tick:
  the tasks' ``target`` (after ``set_target``; on the first tick without one,
  the current pose, position, rotation or CoM becomes it, as in Python),
  ``offset``, ``target_velocity``, ``gain``, the kept ``rows`` and
  ``row_weight`` of a masked task (:meth:`wbc.tasks.base.Masked.set_mask`),
  ``PostureTask.reference`` and ``gain`` (reassigned or edited in place),
  ``JointAccelerationLimit.previous`` (its ``relaxed`` and ``warnings`` are
  written back).  A stack whose levels, limits or solver are no longer the
  objects it was built from (a limit appended, a level edited) is rebuilt
  before its next tick.  Everything else (frames, joints, axes, thresholds,
  limits' ranges, the weights in a level) is read when the engine is built:
  call ``stack.use_engine("native")`` again after changing it.
* ``stack.solve`` is the compiled tick itself (an instance attribute: no
  Python frame in between).
* ``PoseTask.set_target`` stores through C++ once this module is imported
  with its extension (``wbc.tasks.pose._compiled_set_target``: a pin.SE3 and
  a float64 velocity of 6, finite; the same values as its Python code, which
  takes anything else), on either engine; so does ``PositionTask.set_target``
  (``wbc.tasks.position._compiled_set_target``: float64 arrays of 3, finite).
* ``stack.solver.info`` is filled as the Python solver fills it (the skipped
  levels; with ``solver.diagnostics``, each solved level's iterations and
  residual), and so are ``RepulsionTask.last`` and ``SelfCollisionTask.last``
  (:class:`wbc.tasks.base.TickRecord`: read from the compiled tick when
  accessed, nothing built per tick); ``.timings`` with ``.profile()``, and
  ``.level_timings`` per level, time the steps.

The extension is built by ``./dev`` (``python wbc/native/build.py``) against
the venv's own pin 3.8.0; :func:`available` says whether it is importable.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
import pinocchio  # noqa: F401 - loads libpinocchio and boost.python before the extension

if TYPE_CHECKING:
    import pinocchio as pin

    from wbc.limits.base import Limit
    from wbc.qp.hierarchy import HierarchicalSolver
    from wbc.robot.capsules import ClosestPair
    from wbc.robot.model import RobotModel
    from wbc.tasks.base import Task
    from wbc.tasks.blend import Blend

try:
    from wbc.native import _wbc_native as _ext
    _IMPORT_ERROR: str | None = None
except ImportError as exc:  # not built (or built against another environment)
    _ext = None
    _IMPORT_ERROR = str(exc)

log = logging.getLogger("wbc.native")

if _ext is not None:   # the per-tick stores in C++ (the same values as the Python code)
    from wbc.tasks import pose as _pose
    from wbc.tasks import position as _position

    _pose._compiled_set_target = _ext.pose_set_target          # PoseTask.set_target
    _position._compiled_set_target = _ext.position_set_target  # PositionTask.set_target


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


_warned: set[str] = set()


def warn_fallback(reason: str) -> None:
    """Log, once per process and reason, that a stack runs on the Python engine."""
    if reason not in _warned:
        _warned.add(reason)
        log.warning("wbc runs the Python engine (the reference, ~10x slower): %s", reason)


_WEIGHT_KIND = {"beta": 1, "1 - beta": 2}

#: a level below the first with at least this many free variables, whose
#: unconstrained optimum violates a limit, is solved exactly by an active set
#: (``src/hierarchy.hpp``: ``active_set_qp``, the KKT conditions checked)
#: instead of proxsuite; 7-DOF arms never reach it (their levels keep the
#: reference's proxsuite solve bit for bit), a whole body does.  0: never.
EXACT_QP_MIN_VARS = 8


class CompiledStack(Protocol):
    """What :class:`NativeEngine` reads of the stack it compiles (a
    :class:`wbc.stack.Stack`; declared here so that this module does not import
    :mod:`wbc.stack`, which imports it: the stack chooses its engine, the engine
    does not know the stack's module).  The tick also writes the stack's
    ``last_beta``, ``last_pairs`` and ``_warnings`` and calls its
    ``_rebuild_and_solve`` when the stack changed (``eng.set_owner``)."""

    robot: RobotModel
    solver: HierarchicalSolver
    dt: float
    #: priority levels, highest first: entries with ``.task`` and ``.weight``
    #: (a float or ``"beta"`` / ``"1 - beta"``)
    levels: list[list[Any]]
    limits: list[Limit]
    blend: Blend | None

    @property
    def tasks(self) -> list[Task]: ...


def _add_pose(ne: NativeEngine, eng, t, kind: int, value: float, links: list[str]) -> int:
    i = eng.add_pose(int(t.frame_id), t, t.axes == "world", kind, value)
    ne._poses.append((i, t))
    return i


def _add_posture(ne: NativeEngine, eng, t, kind: int, value: float, links: list[str]) -> int:
    return eng.add_posture([int(j) for j in t.index], [int(j) for j in t.q_index],
                           bool(t._plain), t, kind, value)


class _Record:
    """What a twin's tick left for a :class:`wbc.tasks.base.TickRecord` attribute
    of its task (``task._native_record``): read on access, not per tick."""

    __slots__ = ("_eng", "_get", "_convert")

    def __init__(self, eng, get, convert=None) -> None:
        self._eng, self._get, self._convert = eng, get, convert

    def ticks(self) -> int:
        """The engine's ticks so far."""
        return int(self._eng.ticks)

    def record(self, after: int) -> Any:
        """The value of the engine's last tick that computed the task, if that
        tick came after tick ``after``; else None."""
        at, value = self._get()
        if at < 0 or at <= after:
            return None
        return value if self._convert is None else self._convert(value)


def _add_repulsion(ne: NativeEngine, eng, t, kind: int, value: float, links: list[str]) -> int:
    ok = [] if t.links is None else [int(n in t.links) for n in links]
    i = eng.add_repulsion(t.L_min, t.L_max, t.v_max, t.mode, t.rank_threshold, ok, kind, value)
    # RepulsionTask.last: [(pair, rank, rows)] of the last tick that computed it
    from wbc.tasks.base import TickRecord

    TickRecord.attach(t, _Record(eng, lambda: eng.repulsion_last(i)))
    return i


def _add_position(ne: NativeEngine, eng, t, kind: int, value: float, links: list[str]) -> int:
    return eng.add_position(t, int(t.frame_id), t.axes == "world", t.point, kind, value)


def _add_orientation(ne: NativeEngine, eng, t, kind: int, value: float, links: list[str]) -> int:
    return eng.add_orientation(t, int(t.frame_id), t.axes == "world", kind, value)


def _add_com(ne: NativeEngine, eng, t, kind: int, value: float, links: list[str]) -> int:
    return eng.add_com(t, kind, value)


def _add_relative_pose(ne: NativeEngine, eng, t, kind: int, value: float,
                       links: list[str]) -> int:
    return eng.add_relative_pose(t, int(t.frame_id), int(t.root_id), kind, value)


def _add_self_collision(ne: NativeEngine, eng, t, kind: int, value: float,
                        links: list[str]) -> int:
    model = ne.stack.robot.model
    fa = [int(model.getFrameId(a)) for a, _ in t.link_pairs]
    fb = [int(model.getFrameId(b)) for _, b in t.link_pairs]
    i = eng.add_self_collision(t.L_min, t.L_max, t.v_max, [int(i) for i in t._ia],
                               [int(i) for i in t._ib], [int(i) for i in t._owner], fa, fb,
                               kind, value)
    # SelfCollisionTask.last: [((a, b), L)] of the last tick that computed it
    pairs = list(t.link_pairs)
    from wbc.tasks.base import TickRecord

    TickRecord.attach(t, _Record(eng, lambda: eng.self_collision_last(i),
                                 lambda v: [(pairs[k], L) for k, L in v]))
    return i


def _add_damping(ne: NativeEngine, eng, t, kind: int, value: float, links: list[str]) -> int:
    return eng.add_damping([int(j) for j in t.index], kind, value)


#: registered task type -> hook adding its C++ twin to the compiled engine
#: (``src/tasks.hpp``); any other type runs through the callback (its own
#: ``compute_rows`` called from the native tick: :data:`CALLBACK`)
_TASK_HOOKS = {"pose": _add_pose, "posture": _add_posture, "repulsion": _add_repulsion,
               "position": _add_position, "orientation": _add_orientation, "com": _add_com,
               "relative_pose": _add_relative_pose, "damping": _add_damping,
               "self_collision": _add_self_collision}

#: the built-in limit classes with a C++ twin (``src/limits.hpp``), by name;
#: any other limit runs through the callback (its own ``box`` / ``rows``)
_LIMIT_TWINS = ("joint_position", "joint_velocity", "joint_acceleration", "collision_damper")


class NativeEngine:
    """The compiled tick of one :class:`~wbc.stack.Stack` (see the module docstring).

    Built from the stack's own robot, task, limit and solver objects; ``solve``
    has the signature and the results of :meth:`Stack.solve`.
    """

    def __init__(self, stack: CompiledStack) -> None:
        if _ext is None:
            raise NativeUnavailable(unavailable_reason())
        from wbc.tasks import PoseTask
        from wbc.tasks.registry import type_of

        robot = stack.robot
        solver = stack.solver
        # beta natively when the blend is the stack's first repulsion task alone,
        # else the stack's own Blend called back (a self-collision source, several)
        reps = [t for t in stack.tasks if type_of(t) == "repulsion"]
        blend = stack.blend
        native_beta = blend is not None and bool(reps) and blend.sources == [reps[0]]
        eng = _ext.Engine(robot.model, robot.data, stack.dt)
        from wbc.robot.capsules import ClosestPair
        from wbc.tasks.base import TickContext

        #: the TickContext the Python-computed tasks and limits are called with
        self._ctx = TickContext(stack.dt, rank_tol=solver.rank_tol)
        self.stack = stack
        eng.set_callbacks(self._ctx, robot, ClosestPair)
        eng.set_euclidean(bool(robot.euclidean))
        if not (robot.euclidean and robot._all_bounded):   # RobotModel.dof_positions
            dof = [-1] * robot.nv
            for info in robot.joints.values():
                if info.bounded:
                    dof[info.idx_v] = info.idx_q
            eng.set_dof_map(dof)
        eng.set_solver(solver.regularization, solver.min_norm, solver.rank_tol,
                       solver.free_curvature, solver.damping_threshold, solver.damping_max)
        if solver.backend_name == "proxsuite":
            st = solver.backend.settings
            eng.set_proxsuite(float(st.get("eps_abs", 1e-9)), float(st.get("eps_rel", 0.0)),
                              int(st.get("max_iter", 200)))
            eng.set_exact_qp(EXACT_QP_MIN_VARS)
        else:   # qpsolvers: each level's QP solved by the stack's own backend, called back
            from wbc.qp.hierarchy import Constraints

            eng.set_python_backend(solver.backend, Constraints)
        from wbc.qp.hierarchy import SolveInfo

        eng.set_info_class(SolveInfo)   # stack.solver.info, filled by every tick
        eng.set_joint_names(list(robot.dof_names))
        caps = robot.capsules
        links = list(caps.link_names)
        eng.set_links(links)
        eng.add_link_names(list(caps.links))
        eng.set_capsules([int(f) for f in caps.frame_ids], [int(i) for i in caps.capsule_link],
                         np.asarray(caps.a_local, float).reshape(-1, 3),
                         np.asarray(caps.b_local, float).reshape(-1, 3),
                         np.asarray(caps.radius, float))
        rep = reps[0] if native_beta else None
        eng.set_beta(rep is not None, *((rep.L_min, rep.L_max) if rep is not None else (0, 1)))
        if blend is not None and not native_beta:
            eng.set_py_blend(blend)
        #: (engine task id, task object) of the pose tasks
        self._poses: list[tuple[int, PoseTask]] = []
        #: the names of the tasks and limits computed in Python (the callback)
        self.callbacks: list[str] = []
        # the task dispatch: through the registry, by the task's registered type
        # (an unregistered subclass is not its parent's type); no twin: the callback
        for lv in stack.levels:
            eng.new_level()
            for wt in lv:
                t = wt.task
                kind = _WEIGHT_KIND.get(wt.weight, 0) if isinstance(wt.weight, str) else 0
                value = 0.0 if kind else float(wt.weight)
                add = _TASK_HOOKS.get(type_of(t) or "")
                if add is not None:
                    add(self, eng, t, kind, value, links)
                else:
                    eng.add_py_task(t, bool(t.needs_higher), kind, value)
                    self.callbacks.append(f"task {t.name!r}")
        for lim in stack.limits:
            self._add_limit(eng, lim, True)
        # a tick places its tasks' frames and these (stack.update: every frame)
        ee = [] if robot.ee_frame_id is None else [int(robot.ee_frame_id)]
        eng.set_frames([*ee, *(int(f) for f in caps.frame_ids)])
        eng.set_owner(stack, robot)
        eng.watch_structure()
        self._eng = eng
        #: the tick itself (``Stack.solve`` calls it directly)
        self.solve_fast = eng.solve
        self.stack = stack

    def _add_limit(self, eng, lim, in_stack: bool) -> int:
        """Mirror one :mod:`wbc.limits` object in the engine; its id there."""
        from wbc.limits import (
            CollisionDamper,
            JointAccelerationLimit,
            JointPositionLimit,
            JointVelocityLimit,
        )

        f = np.asarray
        if type(lim) not in (CollisionDamper, JointAccelerationLimit, JointPositionLimit,
                             JointVelocityLimit):
            if not in_stack:
                raise NativeUnavailable(f"the native engine takes joint_position and "
                                        f"joint_velocity companions of the acceleration "
                                        f"limit, not {type(lim).__name__}")
            from wbc.limits.base import Limit

            self.callbacks.append(f"limit {lim.name!r}")
            # (its box_lower is called back only when its class has one of its own)
            return eng.add_py_limit(lim, True, type(lim).box_lower is not Limit.box_lower)
        if type(lim) is JointPositionLimit:
            i = eng.add_position_limit(f(lim.q_min, float), f(lim.q_max, float),
                                       f(lim.q_min_hard, float), f(lim.q_max_hard, float),
                                       lim.margin > 0.0, in_stack)
            if lim.reserve > 0.0:
                eng.set_position_reserve(i, f(lim.q_min_low, float), f(lim.q_max_low, float))
            return i
        if type(lim) is JointVelocityLimit:
            return eng.add_velocity_limit(f(lim.v_max, float), in_stack)
        if type(lim) is JointAccelerationLimit:
            comp = []
            for c in lim.companions:
                if type(c) not in (JointPositionLimit, JointVelocityLimit):
                    raise NativeUnavailable(f"the native engine takes joint_position and "
                                            f"joint_velocity companions of the acceleration "
                                            f"limit, not {type(c).__name__}")
                comp.append(self._add_limit(eng, c, False))
            return eng.add_acceleration_limit(f(lim.a_max, float), bool(lim.braking),
                                              f(lim._q_min, float), f(lim._q_max, float),
                                              f(lim._v_max, float), comp, lim, in_stack)
        if type(lim) is CollisionDamper:
            return eng.add_collision_damper(lim.L_i, lim.L_s, lim.xi, in_stack)
        raise AssertionError(type(lim))  # pragma: no cover - dispatched above

    # ---------------------------------------------------------------- state
    @property
    def beta(self) -> float:
        """β of the last tick (A29)."""
        return self._eng.beta

    @property
    def warnings(self) -> list[str]:
        """The last tick's limit warnings (relaxed acceleration bounds, joints
        beyond their position limits)."""
        return self._eng.warnings

    @property
    def level_timings(self) -> list[float]:
        """The last tick's levels in the solve (µs each; the last entry: the
        minimum-norm stage's slot, 0); zeros unless :meth:`profile` is on."""
        return list(self._eng.level_timings)

    @property
    def timings(self) -> tuple[float, float, float, float]:
        """The last tick's steps inside C++ (µs): kinematics, reading the task
        objects + β + limits, task rows, the levels' solve; zeros unless
        :meth:`profile` is on."""
        return tuple(self._eng.timings)

    def profile(self, on: bool = True) -> None:
        """Time the steps of every tick (:attr:`timings`; five clock reads a tick)."""
        self._eng.set_profile(bool(on))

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
    def update(self, q: np.ndarray) -> None:
        """``stack.robot.update(q)`` in C++ (``q`` in rad): the next tick at the
        same ``q`` reuses these kinematics."""
        self._eng.update(q)

    def solve(self, q: np.ndarray, pairs: Sequence[ClosestPair] = (),
              q_ref: np.ndarray | None = None) -> np.ndarray:
        """:meth:`Stack.solve` natively: ``q'`` (rad/s) at ``q`` (rad) and the
        closest pairs; raises ``ValueError`` on a bad ``q`` and
        :class:`~wbc.errors.NoSolutionFound` when a level cannot be solved."""
        return self._eng.solve(q, pairs, q_ref)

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

    def rollout(self, q0: np.ndarray, targets: Sequence[pin.SE3] | np.ndarray,
                velocities: np.ndarray | None = None
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``len(targets)`` ticks in one call, with perfect tracking (A30):
        at ``q_k`` the stack's pose task gets ``targets[k]`` (world; pin.SE3 or
        4 x 4) and ``velocities[k]`` ([v; ω], world-aligned, m/s and rad/s; none:
        at rest), the command is :meth:`Stack.step`'s (its safe stop when a tick
        cannot be solved: ``q' = 0``, or decelerating within the joint
        acceleration limit) and ``q_{k+1} = q_k + q'_k dt``.  No obstacle.
        Returns ``q`` (N+1, nv), ``q'`` (N, nv) and ``ok`` (N,).  Afterwards the
        pose task holds the last target and the limits the last command, as
        after the same ticks one by one."""
        if len(self._poses) != 1:
            raise ValueError("rollout drives the stack's one pose task; this stack has "
                             f"{len(self._poses)}")
        i, task = self._poses[0]
        T = np.ascontiguousarray(
            [getattr(t, "homogeneous", t) for t in targets], dtype=float).reshape(-1, 4, 4)
        v = None if velocities is None else np.ascontiguousarray(velocities, dtype=float)
        Q, QD, ok = self._eng.rollout(q0, i, T, v)
        if len(T):
            import pinocchio as pin

            task.set_target(pin.SE3(T[-1]), None if v is None else v[-1])
        return Q, QD, ok
