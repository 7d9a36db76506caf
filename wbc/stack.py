"""The task stack: the paper's controller as a strict-priority QP (A16-A30).

A :class:`Stack` holds priority levels of weighted tasks, the hard limits and a
:class:`~wbc.qp.HierarchicalSolver`.  Every control tick, :meth:`Stack.solve`
updates the kinematics at ``q``, computes β (A29) from the closest
robot-obstacle pairs, builds each level's rows and solves them by priority;
:meth:`Stack.step` wraps it into a safe :class:`Command` (hold position and
say why when a tick cannot be solved).  The command for a position-controlled
arm is ``θ_d = θ + q' dt`` (A30, with the missing ``dt``).

``tasks/avoid.yaml`` declares the paper's stack: level 1 the EE pose (A17-A18);
level 2 the repulsion (A19-A21) weighted ``1 - β`` and the S1/E1/W1 posture
recovery (A22-A23) weighted ``β``; joint position and velocity limits hard.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from wbc.config.loader import load_model
from wbc.config.stack import (
    CollisionDamperConfig,
    JointAccelerationConfig,
    JointPositionConfig,
    JointVelocityConfig,
    PoseTaskConfig,
    PostureTaskConfig,
    RepulsionTaskConfig,
    StackConfig,
)
from wbc.errors import ConfigError, NoSolutionFound
from wbc.limits import (
    CollisionDamper,
    JointAccelerationLimit,
    JointPositionLimit,
    JointVelocityLimit,
    Limit,
)
from wbc.limits.base import back_at_limit_speed
from wbc.qp import Constraints, HierarchicalSolver, Level, paper_closed_form
from wbc.robot.capsules import ClosestPair
from wbc.robot.model import RobotModel, load_robot
from wbc.tasks import PoseTask, PostureTask, RepulsionTask, Task, TickContext
from wbc.tasks.blend import beta_from_pairs

log = logging.getLogger("wbc.stack")

WeightSpec = float | str  # a number, "beta" or "1 - beta"


class WeightedTask:
    """A task in a level with its weight: a number, ``"beta"`` or ``"1 - beta"``."""

    __slots__ = ("task", "weight", "_kind", "_value")

    def __init__(self, task: Task, weight: WeightSpec = 1.0) -> None:
        if isinstance(weight, str) and weight not in ("beta", "1 - beta"):
            raise ValueError(f"weight must be a number, 'beta' or '1 - beta', got {weight!r}")
        if not isinstance(weight, str) and not weight >= 0:
            raise ValueError(f"weight must be >= 0, got {weight!r}")
        self.task = task
        self.weight = weight
        self._kind = weight if isinstance(weight, str) else None
        self._value = 0.0 if isinstance(weight, str) else float(weight)

    def value(self, beta: float) -> float:
        k = self._kind
        if k is None:
            return self._value
        return beta if k == "beta" else 1.0 - beta


@dataclass
class Command:
    """The result of one tick.

    ``q_dot`` joint velocities (rad/s); ``q_target = q + q_dot dt`` the position
    command (A30); ``ok`` False when the tick fell back to holding position, with
    ``message`` saying why; ``beta`` the blend weight used.
    """

    q_dot: np.ndarray
    q_target: np.ndarray
    beta: float
    ok: bool = True
    message: str = ""
    warnings: list[str] = field(default_factory=list)


class Stack:
    """Priority levels of weighted tasks under hard limits; see the module docstring."""

    def __init__(self, robot: RobotModel, levels: Sequence[Sequence[WeightedTask]],
                 limits: Sequence[Limit] = (), solver: HierarchicalSolver | None = None,
                 dt: float = 0.01, names: Sequence[str] | None = None) -> None:
        if not levels or any(len(lv) == 0 for lv in levels):
            raise ValueError("a stack needs at least one level, and no level may be empty")
        if not dt > 0:
            raise ValueError(f"dt must be > 0 s, got {dt}")
        self.robot = robot
        self.levels = [list(lv) for lv in levels]
        self.names = list(names) if names else [f"level{i}" for i in range(len(levels))]
        self.limits = list(limits)
        self.solver = solver or HierarchicalSolver(robot.nv)
        self.dt = float(dt)
        self.repulsion = next((wt.task for lv in self.levels for wt in lv
                               if isinstance(wt.task, RepulsionTask)), None)
        uses_beta = any(isinstance(wt.weight, str) for lv in self.levels for wt in lv)
        if uses_beta and self.repulsion is None:
            raise ValueError("weights 'beta' / '1 - beta' need a repulsion task (its L_min, L_max)")
        self.pose = next((wt.task for lv in self.levels for wt in lv
                          if isinstance(wt.task, PoseTask)), None)
        self.last_beta = 1.0
        self.last_pairs: list[ClosestPair] = []
        self._last_good_q: np.ndarray | None = None
        self._warnings: list[str] = []
        self._needs_higher = any(isinstance(wt.task, RepulsionTask) and wt.task.mode == "auto"
                                 for lv in self.levels[1:] for wt in lv)
        n = robot.nv
        self._inf = np.full(n, np.inf)
        self._ninf = np.full(n, -np.inf)
        self._ctx = TickContext(self.dt, rank_tol=self.solver.rank_tol)
        #: the compiled tick (``use_engine("native")``), or None: the Python one
        self._native = None

    @property
    def engine(self) -> str:
        """``"python"`` (the reference) or ``"native"`` (:mod:`wbc.native`)."""
        return "python" if self._native is None else "native"

    def use_engine(self, engine: str) -> None:
        """Run the ticks in Python (``"python"``, the reference) or in the compiled
        extension (``"native"``, :mod:`wbc.native`: the same command, one C++
        call).  Raises :class:`wbc.native.NativeUnavailable` when the extension
        is not built or the stack uses something it does not support."""
        if engine == "python":
            self._native = None
        elif engine == "native":
            from wbc.native import NativeEngine

            self._native = NativeEngine(self)
        else:
            raise ValueError(f"engine must be 'python' or 'native', got {engine!r}")

    def set_posture_reference(self, q: np.ndarray) -> None:
        """Make ``q`` (rad, all controlled joints) the reference of every posture
        task (A23): e.g. the grasp posture, so that recovery (β -> 1) brings the
        arm back to where it was before the obstacle came."""
        q = np.asarray(q, dtype=float)
        for lv in self.levels:
            for wt in lv:
                if isinstance(wt.task, PostureTask):
                    wt.task.reference = q[wt.task.index].copy()

    def set_dt(self, dt: float) -> None:
        """Change the control period (s) used by the limits and the command (A30)."""
        if not dt > 0:
            raise ValueError(f"dt must be > 0 s, got {dt}")
        self.dt = float(dt)
        self._ctx.dt = self.dt
        if self._native is not None:
            self._native.set_dt(self.dt)

    # ------------------------------------------------------------------ pieces
    def beta(self, pairs: Sequence[ClosestPair]) -> float:
        """(A29) corrected, from the repulsion task's thresholds (1 without one)."""
        if self.repulsion is None:
            return 1.0
        return beta_from_pairs(pairs, self.repulsion.L_min, self.repulsion.L_max)

    def constraints(self, ctx: TickContext) -> tuple[Constraints, list[str]]:
        """Intersect the limits' boxes, stack their rows.  Where a position box and
        the velocity box do not meet (a joint already beyond its limit by more
        than ``v_max dt``), the joint is sent back at the limiting speed and a
        warning says so."""
        lb = ub = None
        Cs, ls, us = [], [], []
        for lim in self.limits:
            box = lim.box(self.robot, ctx)
            if box is not None:
                lb = box[0] if lb is None else np.maximum(lb, box[0])
                ub = box[1] if ub is None else np.minimum(ub, box[1])
            rows = lim.rows(self.robot, ctx)
            if rows is not None:
                Cs.append(rows[0])
                ls.append(rows[1])
                us.append(rows[2])
        if lb is None:
            lb, ub = self._ninf, self._inf
        warnings = [w for lim in self.limits for w in getattr(lim, "warnings", ())]
        lb, ub, bad = back_at_limit_speed(lb, ub)   # (~1 µs a tick)
        for i in np.flatnonzero(bad):
            warnings.append(f"joint {self.robot.joint_names[i]} is beyond its position "
                            f"limit by more than v_max*dt: returning at the limit speed")
        if Cs:
            return Constraints(lb, ub, np.vstack(Cs), np.concatenate(ls), np.concatenate(us),
                               checked=True), warnings
        return Constraints(lb, ub, checked=True), warnings

    def level_problems(self, ctx: TickContext) -> list[Level]:
        """Each level's row blocks ``(A, b, w)`` at the current state (tasks of
        weight 0 left out)."""
        out = []
        higher: list[np.ndarray] = []
        robot = self.robot
        for k, lv in enumerate(self.levels):
            if self._needs_higher:
                ctx.set_higher(np.vstack(higher) if higher else None)
                if k == 1 and ctx.higher_jacobian is not None and len(out[0].parts) == 1:
                    # level 0's SVD: computed once, shared with the solver
                    ctx.higher_null_space()
                    out[0].svd = ctx.svd
            parts = []
            for wt in lv:
                w = wt.value(ctx.beta)
                if w <= 0.0:
                    continue
                A, b = wt.task.compute_rows(robot, ctx)
                if A.shape[0] == 0:
                    continue
                task = wt.task
                rw = task.row_weight
                parts.append((A, b, w, task.gram) if rw is None else (A, b, w * rw, None))
                if self._needs_higher:
                    higher.append(A)
            out.append(Level(parts=parts))
        return out

    # ------------------------------------------------------------------- solve
    def solve(self, q: np.ndarray, pairs: Sequence[ClosestPair] = (),
              q_ref: np.ndarray | None = None) -> np.ndarray:
        """Joint velocities ``q'`` (rad/s) at joint positions ``q`` (rad).

        ``pairs``: closest robot-obstacle pairs (world frame).  ``q_ref``: the
        configuration the command will be integrated from (``θ_d = q_ref + q' dt``;
        default ``q``): the joint position limits hold on ``q_ref + q' dt``.
        Raises :class:`NoSolutionFound` when a level cannot be solved,
        ``ValueError`` on a bad ``q``.
        """
        nat = self._native
        if nat is not None:   # the compiled tick (wbc.native): same result, one call
            try:
                return nat.solve(q, pairs, q_ref)
            finally:
                self.last_beta, self.last_pairs, self._warnings = nat.beta, pairs, nat.warnings
        if type(q) is not np.ndarray:
            q = np.asarray(q, dtype=float)
        if q.shape != (self.robot.nv,):
            raise ValueError(f"q must have shape ({self.robot.nv},), got {q.shape}")
        if not np.isfinite(q).all():
            raise ValueError(f"q has non-finite entries: {q.tolist()}")
        self.robot.update(q)
        b = self.beta(pairs) if self.repulsion is not None else 1.0
        self.last_beta, self.last_pairs = b, pairs
        ctx = self._ctx
        ctx.pairs, ctx.beta, ctx.q_ref = pairs, b, q_ref
        ctx.set_higher(None)
        cons, self._warnings = self.constraints(ctx)
        return self.solver.solve(self.level_problems(ctx), cons)

    def step(self, q: np.ndarray, pairs: Sequence[ClosestPair] = (),
             q_ref: np.ndarray | None = None) -> Command:
        """A safe tick: the QP command, or hold position (``q_dot = 0``) with the reason.

        The tasks' errors and Jacobians are taken at ``q`` (the measured joints);
        the command is ``θ_d = q_ref + q' dt`` (``q_ref`` defaults to ``q``: (A30)).
        Integrating from the previous command instead of the measurement gives
        the EE error integral action against a compliant servo under load.
        """
        q = np.asarray(q, dtype=float)
        valid = q.shape == (self.robot.nv,) and bool(np.all(np.isfinite(q)))
        base = q if q_ref is None else np.asarray(q_ref, dtype=float)
        try:
            if q_ref is not None and (base.shape != q.shape or not np.isfinite(base).all()):
                raise ValueError(f"q_ref must be finite with shape {q.shape}")
            qd = self.solve(q, pairs, None if q_ref is None else base)
        except (NoSolutionFound, ValueError) as exc:
            hold = (base.copy() if np.isfinite(base).all() and base.shape == q.shape
                    else q.copy()) if valid else self._last_good_q
            if hold is None:
                raise ValueError(f"no safe command: {exc}, and no earlier valid joint "
                                 "positions to hold") from None
            log.warning("tick not solved, holding position: %s", exc)
            for lim in self.limits:
                lim.command_sent(np.zeros(self.robot.nv))
            return Command(np.zeros(self.robot.nv), hold.copy(), self.last_beta, ok=False,
                           message=str(exc))
        self._last_good_q = q.copy()
        for lim in self.limits:
            lim.command_sent(qd)
        return Command(qd, base + qd * self.dt, self.last_beta, warnings=list(self._warnings))

    def closed_form(self, q: np.ndarray, pairs: Sequence[ClosestPair] = ()) -> np.ndarray:
        """The paper's (A28) on this stack's own tasks, ignoring limits (a reference).

        Needs a pose task on the first level; the repulsion and posture tasks of
        the second level give ``f_o`` and ``f_r``.
        """
        self.robot.update(np.asarray(q, dtype=float))
        pairs = list(pairs)
        b = self.beta(pairs)
        ctx = TickContext(self.dt, pairs, b, rank_tol=self.solver.rank_tol)
        top = [wt.task for wt in self.levels[0]]
        if len(top) != 1 or not isinstance(top[0], PoseTask):
            raise ValueError("closed form needs exactly one pose task on the first level")
        J_e, x_e = top[0].compute_rows(self.robot, ctx)
        ctx.set_higher(J_e)
        J_o = x_o = J_r = x_r = None
        for wt in (self.levels[1] if len(self.levels) > 1 else []):
            A, r = wt.task.compute_rows(self.robot, ctx)
            if isinstance(wt.task, RepulsionTask):
                J_o, x_o = A, r
            elif isinstance(wt.task, PostureTask):
                J_r, x_r = A, r
        return paper_closed_form(J_e, x_e, J_o, x_o, J_r, x_r, b)


# ---------------------------------------------------------------- from config
def build_stack(cfg: StackConfig, robot: RobotModel | None = None,
                source: str | Path | None = None) -> Stack:
    """Build a :class:`Stack` from a validated config; check names against the robot."""
    base = Path(source).resolve().parent if source else Path.cwd()

    def err(msg: str, fld: str, value: object) -> ConfigError:
        return ConfigError(msg, file=source, field=fld, value=value)

    if robot is None:
        rpath = base / cfg.robot
        if not rpath.is_file():
            raise err("robot description not found", "robot", cfg.robot)
        robot = load_robot(rpath)
    levels: list[list[WeightedTask]] = []
    names = []
    has_rep = any(isinstance(t, RepulsionTaskConfig) for lv in cfg.levels for t in lv.tasks)
    for i, lv in enumerate(cfg.levels):
        tasks = []
        names.append(lv.name or f"level{i}")
        for j, t in enumerate(lv.tasks):
            where = f"levels[{i}].tasks[{j}]"
            if isinstance(t.weight, str) and not has_rep:
                raise err("weight 'beta' / '1 - beta' needs a repulsion task in the stack",
                          f"{where}.weight", t.weight)
            if isinstance(t, PoseTaskConfig):
                frame = t.frame or robot.config.ee_frame
                if not robot.model.existFrame(frame):
                    raise err("frame not in the robot model", f"{where}.frame", frame)
                task: Task = PoseTask(robot, frame, gain=np.asarray(t.gain, float),
                                      name=t.name or "pose")
            elif isinstance(t, RepulsionTaskConfig):
                for k, link in enumerate(t.links or []):
                    if link not in robot.capsules.link_names:
                        raise err(f"no capsule on this link; links with capsules: "
                                  f"{robot.capsules.link_names}", f"{where}.links[{k}]", link)
                task = RepulsionTask(robot, t.L_min, t.L_max, t.v_max, t.mode, t.rank_threshold,
                                     t.links, name=t.name or "repulsion")
                task.per = t.per  # type: ignore[attr-defined]
            elif isinstance(t, PostureTaskConfig):
                joints = t.joints if t.joints is not None else robot.config.recovery_joints
                if not joints:
                    raise err("no joints given and the robot has no recovery_joints",
                              f"{where}.joints", t.joints)
                for k, jn in enumerate(joints):
                    if jn not in robot.joint_index:
                        raise err(f"not a controlled joint; controlled: {robot.joint_names}",
                                  f"{where}.joints[{k}]", jn)
                ref = None
                if t.reference is not None:
                    for jn in t.reference:
                        if jn not in joints:
                            raise err("reference for a joint the task does not drive",
                                      f"{where}.reference.{jn}", jn)
                    ref = [t.reference.get(jn, float(robot.q_ref[robot.joint_index[jn]]))
                           for jn in joints]
                task = PostureTask(robot, joints, gain=t.gain, reference=ref,
                                   name=t.name or "posture")
            else:  # pragma: no cover - the schema admits no other type
                raise err("unknown task type", f"{where}.type", t.type)
            tasks.append(WeightedTask(task, t.weight))
        levels.append(tasks)
    limits: list[Limit] = []
    for i, c in enumerate(cfg.constraints):
        if isinstance(c, JointPositionConfig):
            try:
                limits.append(JointPositionLimit(robot, c.margin))
            except ValueError as exc:
                raise err(str(exc), f"constraints[{i}].margin", c.margin) from None
        elif isinstance(c, JointVelocityConfig):
            limits.append(JointVelocityLimit(robot, c.scale))
        elif isinstance(c, CollisionDamperConfig):
            limits.append(CollisionDamper(c.L_influence, c.L_security, c.xi))
        elif isinstance(c, JointAccelerationConfig):
            if isinstance(c.a_max, dict):
                for jn in c.a_max:
                    if jn not in robot.joint_index:
                        raise err(f"not a controlled joint; controlled: {robot.joint_names}",
                                  f"constraints[{i}].a_max.{jn}", jn)
                    if not (math.isfinite(c.a_max[jn]) and c.a_max[jn] > 0):
                        raise err("a_max must be finite and greater than 0 rad/s^2",
                                  f"constraints[{i}].a_max.{jn}", c.a_max[jn])
                missing = [jn for jn in robot.joint_names if jn not in c.a_max]
                if missing:
                    raise err(f"no a_max for the controlled joints {missing}",
                              f"constraints[{i}].a_max", c.a_max)
            limits.append(JointAccelerationLimit(robot, c.a_max, braking=c.braking))
    for lim in limits:   # the acceleration bound stays within the position/velocity box
        if isinstance(lim, JointAccelerationLimit):
            lim.set_companions([x for x in limits
                                if isinstance(x, (JointPositionLimit, JointVelocityLimit))])
    try:
        solver = HierarchicalSolver(robot.nv, cfg.solver.backend, cfg.solver.regularization,
                                    cfg.solver.min_norm, **cfg.solver.settings)
    except (ValueError, TypeError) as exc:
        raise err(str(exc), "solver.backend", cfg.solver.backend) from None
    stack = Stack(robot, levels, limits, solver, cfg.dt, names)
    if cfg.solver.engine != "python":
        from wbc.native import NativeUnavailable

        try:
            stack.use_engine(cfg.solver.engine)
        except NativeUnavailable as exc:
            raise err(str(exc), "solver.engine", cfg.solver.engine) from None
    return stack


def load_stack(path: str | Path, robot: RobotModel | None = None) -> Stack:
    """Load and validate a stack YAML (and its robot), then build the :class:`Stack`."""
    cfg = load_model(StackConfig, path)
    return build_stack(cfg, robot, source=path)
