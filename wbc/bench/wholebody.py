"""The whole-body case of ``wbc bench tick``: the humanoid, wbc beside placo and pink.

Problem (Talos, example-robot-data's ``talos_reduced.urdf`` as
``robots/talos.yaml`` loads it: a free-flyer root and 32 joints, nq 39, nv 38;
start at the half-sitting posture, the base 1.01927 m up; dt = 0.01 s):

1. both soles (``left_sole_link``, ``right_sole_link``) fixed at their start
   poses (6-D each);
2. the centre of mass's x and y at the centre of the support polygon (the
   midpoint of the two soles' origins; its height free): 5.9 mm from the
   start CoM, so the first ticks move the whole body;
3. the right hand (``gripper_right_base_link``) position on a 5 cm circle in
   the world y-z plane through its start position, one revolution per 2 s
   (the target of tick ``k`` is the circle at ``t = (k + 1) dt``: where the
   hand should be after the tick); its orientation free;
4. every joint (not the base) to the half-sitting posture, lightly;

joint position and velocity limits hard (the URDF's; the base has none).
Dead-beat gains (1/dt) and no target feed-forward in every task, as pink's
and placo's tasks are (``J Δq = e``).

What each solver is given:

* wbc (``wbc_wholebody``): the strict hierarchy of ``tasks/humanoid.yaml``
  with the benchmark's gains: level 1 the two 6-D foot poses,
  level 2 the CoM (mask x, y), level 3 the hand's position, level 4 the
  posture, limits hard in every level.  ``wbc_wholebody_weighted``: placo's
  problem exactly, the feet as level 1 and one weighted level below (CoM
  ``W_COM``, hand ``W_HAND``, posture ``W_POSTURE``).  The native engine is
  tried first; where it refuses the stack the case says why and runs on the
  Python engine only.
* placo: the feet ``hard`` frame tasks (equality constraints of its QP); the
  CoM (``mask.set_axises("xy")``), the hand's position and the joints task
  ``soft`` with weights ``W_COM``, ``W_HAND``, ``W_POSTURE`` (placo adds
  ``w |A Δq - b|²``); its internal regularisation set to wbc's ``ε`` (1e-10
  instead of 1e-8, which is 1 % of the posture weight).
* pink (no hard tasks): the feet ``FrameTask``s with cost ``FOOT_COST`` (a
  weight ``FOOT_COST² = 1e4``, 100 times the CoM's; pink's costs enter
  squared; a weight of 1e6 conditions the Hessian to 1e12 against the posture
  and daqp's step then differs by 2e-3 rad in the null space), ``ComTask`` with
  costs ``(√W_COM, √W_COM, 0)``, the hand a ``FrameTask`` with orientation
  cost 0, ``PostureTask`` cost ``√W_POSTURE``; its default configuration and
  velocity limits; daqp; ``safety_break=False`` (as pink's humanoid examples:
  daqp leaves the grippers, at their upper limit 0 in the start posture, 1e-6
  rad beyond it, and pink's limit check would then raise; its per-tick warnings
  are counted, ``limit_warnings``, not printed).

One timed tick (targets precomputed, errors measured outside, by one referee
model for all three):

* wbc: ``hand.set_target(p_k)``; ``q = robot.integrate(q, stack.solve(q) dt)``.
* placo: ``hand.target_world = p_k``; ``solver.solve(True)``;
  ``robot.update_kinematics()``.
* pink: ``hand.set_target(T_k)`` (``p_k``, the start orientation at cost 0);
  ``solve_ik(..., solver="daqp")``; ``integrate_inplace``.

Tracking figures (the referee: pinocchio on the wbc model, the same
configuration vector for all three: the peers' models are checked to order
the joints as wbc's): the hand's largest position error after
``peers.TRANSIENT``, the feet's largest drift from their start poses (m, rad)
over every tick, the CoM's largest x-y error after the transient, the largest
joint position-limit violation (rad, m; negative: inside); and the
task errors after the first tick (``first_errors``: feet 12, CoM x-y 2, hand
3) and the first step ``q_1 ⊖ q_0`` (``first_dq``, rad and m), the same for
every solver that solves the same problem (the table prints each one's
largest difference from placo's).  The figures are medians and 99th
percentiles of the timed ticks (µs), after warm-up, GC paused.
"""

from __future__ import annotations

import gc
import importlib.metadata
import logging
import re
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from wbc.bench import peers
from wbc.robot.model import RobotModel

ROOT = Path(__file__).resolve().parents[2]
ROBOT_YAML = ROOT / "robots" / "talos.yaml"
FEET = ("left_sole_link", "right_sole_link")
HAND = "gripper_right_base_link"
DT = peers.DT
W_COM = 1e2          # soft weights of the peers' objective (and of wbc_wholebody_weighted)
W_HAND = 1.0
W_POSTURE = peers.POSTURE_COST ** 2
FOOT_COST = 1e2      # pink: the feet's cost (weight 1e4 = 100 W_COM); placo and wbc hold them hard
#: placo's internal ``r |Δq|²`` (default 1e-8: 1 % of W_POSTURE, it moves the first
#: step's null-space motion by 3e-5 rad): wbc's ε
PLACO_REGULARIZATION = 1e-10


@dataclass
class Problem:
    """The start state, the targets and the referee model (world frame, m)."""

    robot: RobotModel                 # robots/talos.yaml
    q0: np.ndarray                    # nq 39: base (x y z qx qy qz qw), then the joints
    feet: tuple[pin.SE3, pin.SE3]     # the soles' start poses
    com_xy: np.ndarray                # the support polygon's centre (x, y)
    hand: np.ndarray                  # hand targets, one per tick (n, 3)
    joint_names: list[str]            # pinocchio's order (no universe, with root_joint)

    @property
    def urdf(self) -> str:
        return str(self.robot.urdf_path)

    def errors(self, q: np.ndarray, k: int) -> np.ndarray:
        """Task errors at ``q`` after tick ``k``: feet (2 x [position m, rotation
        rad] as 6-D log errors, 12), CoM x-y (2), hand position (3)."""
        model, data = self.robot.model, self._data
        pin.framesForwardKinematics(model, data, q)
        c = pin.centerOfMass(model, data, q, False)
        out = [pin.log6(T.actInv(data.oMf[model.getFrameId(f)])).vector
               for T, f in zip(self.feet, FEET, strict=True)]
        out.append(c[:2] - self.com_xy)
        out.append(data.oMf[model.getFrameId(HAND)].translation - self.hand[k])
        return np.concatenate(out)

    def __post_init__(self) -> None:
        self._data = self.robot.model.createData()


def problem(n_ticks: int) -> Problem:
    """The problem for ``n_ticks`` ticks (see the module docstring)."""
    from wbc.robot import load_robot

    robot = load_robot(ROBOT_YAML)
    q0 = robot.neutral()
    robot.update(q0)
    model = robot.model
    feet = tuple(pin.SE3(robot.frame_pose(model.getFrameId(f))) for f in FEET)
    com_xy = 0.5 * (feet[0].translation + feet[1].translation)[:2]
    p0 = robot.frame_pose(model.getFrameId(HAND)).translation.copy()
    w = 2.0 * np.pi / peers.PERIOD
    t = (np.arange(n_ticks) + 1) * DT
    hand = p0 + peers.RADIUS * np.stack([0.0 * t, np.cos(w * t) - 1.0, np.sin(w * t)], axis=1)
    return Problem(robot, q0, feet, com_xy, hand, list(model.names)[1:])


def _summary(pb: Problem, timed: tuple[list[int], list[int], list[np.ndarray]], warmup: int,
             **extra) -> dict:
    """The figures of a run (see the module docstring) from its times and the
    configuration after each tick."""
    times_ns, cpu_ns, qs = timed
    t = np.asarray(times_ns[warmup:], dtype=float) / 1e3
    E = np.array([pb.errors(q, k) for k, q in enumerate(qs)])
    lo, hi = pb.robot.limits.q_min, pb.robot.limits.q_max
    x = np.array([pb.robot.dof_positions(q) for q in qs])
    k0 = min(int(round(peers.TRANSIENT / DT)), len(E) - 1)   # short runs: the last tick
    feet = E[:, :12].reshape(len(E), 2, 6)
    return {"median_us": float(np.median(t)), "p99_us": float(np.percentile(t, 99)),
            **peers.cpu_figures(cpu_ns[warmup:]),
            "max_hand_err_m": float(np.linalg.norm(E[k0:, 14:17], axis=1).max()),
            "max_feet_drift_m": float(np.linalg.norm(feet[:, :, :3], axis=2).max()),
            "max_feet_drift_rad": float(np.linalg.norm(feet[:, :, 3:], axis=2).max()),
            "max_com_err_m": float(np.linalg.norm(E[k0:, 12:14], axis=1).max()),
            "max_limit_violation_rad": float(np.maximum(np.max(lo - x), np.max(x - hi))),
            "first_errors": E[0], "first_dq": pb.robot.difference(pb.q0, qs[0]), "errors": E,
            **extra}


def _timed(n: int, tick, state) -> tuple[list[int], list[int], list[np.ndarray]]:
    """Run ``tick(k)`` n times, timed, GC paused; ``state()`` gives the q (wbc
    order) after each tick.  Returns the wall and thread CPU times (ns) and the
    configurations."""
    times, cpu, qs = [], [], []
    pc, tc = time.perf_counter_ns, time.thread_time_ns
    gc.collect()
    gc.disable()
    try:
        for k in range(n):
            c0, t0 = tc(), pc()
            tick(k)
            t1, c1 = pc(), tc()
            times.append(t1 - t0)
            cpu.append(c1 - c0)
            qs.append(np.array(state()))
    finally:
        gc.enable()
    return times, cpu, qs


# ------------------------------------------------------------------------ wbc
def wbc_stack(pb: Problem, weighted: bool = False, engine: str = "python"):
    """wbc's stack on the problem, on ``engine``: (stack, hand task).
    ``weighted``: the feet, then one weighted level (placo's problem); else the
    strict four levels."""
    from wbc.limits import JointPositionLimit, JointVelocityLimit
    from wbc.stack import Stack
    from wbc.tasks import ComTask, PoseTask, PositionTask, PostureTask

    robot = pb.robot
    g = 1.0 / DT
    feet = []
    for f, T in zip(FEET, pb.feet, strict=True):
        task = PoseTask(robot, f, gain=g, name=f)
        task.set_target(T)
        feet.append(task)
    com = ComTask(robot, target=[*pb.com_xy, 0.0], gain=g, mask=[True, True, False])
    hand = PositionTask(robot, HAND, target=pb.hand[0], gain=g, name="hand")
    joints = [n for n in robot.joint_names if n != robot.floating_joint]
    posture = PostureTask(robot, joints, gain=g)
    lower = ([[(com, W_COM), (hand, W_HAND), (posture, W_POSTURE)]] if weighted
             else [[com], [hand], [posture]])
    stack = Stack(robot, [feet, *lower], [JointPositionLimit(robot), JointVelocityLimit(robot)],
                  dt=DT, engine=engine)
    return stack, hand


def run_wbc(n_ticks: int, warmup: int = peers.WARMUP, engine: str = "python",
            weighted: bool = False) -> dict:
    """wbc on the problem, on ``engine``; see the module docstring."""
    pb = problem(warmup + n_ticks)
    stack, hand = wbc_stack(pb, weighted, engine)
    robot, dt = pb.robot, DT
    q = pb.q0.copy()

    def tick(k: int) -> None:
        nonlocal q
        hand.set_target(pb.hand[k])
        q = robot.integrate(q, stack.solve(q) * dt)

    return _summary(pb, _timed(warmup + n_ticks, tick, lambda: q), warmup, engine=engine,
                    q_final=q)


# ---------------------------------------------------------------------- placo
def run_placo(n_ticks: int, warmup: int = peers.WARMUP) -> dict:
    """placo: feet hard, CoM / hand / posture soft; see the module docstring."""
    import placo

    pb = problem(warmup + n_ticks)
    txt = re.sub(r"<(visual|collision)\b.*?</\1>", "", Path(pb.urdf).read_text(), flags=re.S)
    robot = placo.RobotWrapper(pb.urdf, placo.Flags.ignore_collisions, txt)
    if list(robot.model.names)[1:] != pb.joint_names:
        raise RuntimeError("placo's model orders the joints differently: "
                           f"{list(robot.model.names)[1:]}")
    robot.state.q = pb.q0.copy()
    robot.update_kinematics()
    solver = placo.KinematicsSolver(robot)
    solver.problem.regularization = PLACO_REGULARIZATION
    solver.dt = DT
    solver.enable_joint_limits(True)
    solver.enable_velocity_limits(True)
    for f, T in zip(FEET, pb.feet, strict=True):
        solver.add_frame_task(f, T.homogeneous).configure(f, "hard")
    com = solver.add_com_task(np.array([*pb.com_xy, 0.0]))
    com.mask.set_axises("xy")
    com.configure("com", "soft", W_COM)
    hand = solver.add_position_task(HAND, pb.hand[0])
    hand.configure("hand", "soft", W_HAND)
    posture = solver.add_joints_task()
    posture.set_joints({n: float(robot.get_joint(n)) for n in robot.joint_names()})
    posture.configure("posture", "soft", W_POSTURE)

    def tick(k: int) -> None:
        hand.target_world = pb.hand[k]
        solver.solve(True)
        robot.update_kinematics()

    timed = _timed(warmup + n_ticks, tick, lambda: robot.state.q)
    return _summary(pb, timed, warmup, q_final=robot.state.q.copy(),
                    version=importlib.metadata.version("placo"))


# ----------------------------------------------------------------------- pink
def run_pink(n_ticks: int, warmup: int = peers.WARMUP, solver: str = "daqp") -> dict:
    """pink: every task soft (feet at weight 1e6); see the module docstring."""
    import pink
    from pink.tasks import ComTask, FrameTask, PostureTask

    pb = problem(warmup + n_ticks)
    model = pin.buildModelFromUrdf(pb.urdf, pin.JointModelFreeFlyer())
    if list(model.names)[1:] != pb.joint_names:
        raise RuntimeError(f"pink's model orders the joints differently: {list(model.names)}")
    configuration = pink.Configuration(model, model.createData(), pb.q0.copy())
    tasks = []
    for f, T in zip(FEET, pb.feet, strict=True):
        foot = FrameTask(f, position_cost=FOOT_COST, orientation_cost=FOOT_COST)
        foot.set_target(T)
        tasks.append(foot)
    c = float(np.sqrt(W_COM))
    com = ComTask(cost=np.array([c, c, 0.0]))
    com.set_target(np.array([*pb.com_xy, 0.0]))
    hand = FrameTask(HAND, position_cost=float(np.sqrt(W_HAND)), orientation_cost=0.0)
    posture = PostureTask(cost=float(np.sqrt(W_POSTURE)))
    posture.set_target(pb.q0.copy())
    tasks += [com, hand, posture]
    R0 = configuration.get_transform_frame_to_world(HAND).rotation.copy()
    Ts = [pin.SE3(R0, p) for p in pb.hand]
    solve_ik = pink.solve_ik

    def tick(k: int) -> None:
        hand.set_target(Ts[k])
        v = solve_ik(configuration, tasks, DT, solver=solver, safety_break=False)
        configuration.integrate_inplace(v, DT)

    warned = _PinkLimitWarnings()
    root = logging.getLogger()
    root.addFilter(warned)
    try:
        timed = _timed(warmup + n_ticks, tick, lambda: configuration.q)
    finally:
        root.removeFilter(warned)
    return _summary(pb, timed, warmup, q_final=configuration.q.copy(), version=pink.__version__,
                    limit_warnings=warned.count)


class _PinkLimitWarnings(logging.Filter):
    """Counts and drops pink's per-tick "out of limits" warnings (logged on the
    root logger by ``Configuration.check_limits`` with ``safety_break=False``)."""

    def __init__(self) -> None:
        super().__init__()
        self.count = 0

    def filter(self, record: logging.LogRecord) -> bool:
        if "out of limits" in record.getMessage() and "pink" in record.pathname:
            self.count += 1
            return False
        return True


# ------------------------------------------------------------------------ run
def native_refusal() -> str | None:
    """Why the native engine refuses wbc's whole-body stack (None: it runs it)."""
    from wbc.native import NativeUnavailable

    try:
        wbc_stack(problem(1), engine="native")
    except NativeUnavailable as exc:
        return str(exc)
    return None


def run(quick: bool = False, ticks: tuple[int, int] | None = None) -> dict:
    """The whole-body case beside placo and pink: prints the table, returns the
    figures (``wholebody`` in ``wbc bench tick --json``).  ``ticks``: (timed,
    warm-up) ticks of each run, default 1000 after 100 (``quick``: 200 after 50)."""
    n, warmup = ticks or ((200, 50) if quick else (1000, 100))
    refused = native_refusal()
    res = {"wbc_wholebody": run_wbc(n, warmup, "native" if refused is None else "python")}
    if refused is None:
        res["wbc_python_wholebody"] = run_wbc(n, warmup, "python")
    res["wbc_wholebody_weighted"] = run_wbc(
        n, warmup, "native" if refused is None else "python", weighted=True)
    res["placo_wholebody"] = run_placo(n, warmup)
    res["pink_wholebody"] = run_pink(n, warmup)
    pl = res["placo_wholebody"]
    print(f"whole-body tick (Talos nv 38: feet fixed, CoM x-y, right hand on a "
          f"{peers.RADIUS * 100:g} cm circle, posture; joint limits; {n} timed ticks each "
          f"after {warmup}; µs per tick, wall and thread CPU (median, best 100-tick batch); "
          f"wbc engine: {res['wbc_wholebody']['engine']}"
          + ("" if refused is None else f"; native not yet: {refused}") + ")")
    print(f"{'case':24s} {'median':>8s} {'p99':>8s} {'cpu':>8s} {'best':>8s}  "
          f"{'/placo (wall, cpu, best)':>25s}  hand mm  feet µm/µrad  CoM µm  limits  "
          "first tick vs placo: errors, Δq")
    out: dict = {"native_refused": refused, "n_ticks": n}
    for key, r in res.items():
        d = float(np.abs(r["first_errors"] - pl["first_errors"]).max())
        d_dq = float(np.abs(r["first_dq"] - pl["first_dq"]).max())
        ratios = [r[c] / pl[c] for c in ("median_us", "cpu_median_us", "cpu_best_us")]
        print(f"{key:24s} {r['median_us']:8.1f} {r['p99_us']:8.1f} {r['cpu_median_us']:8.1f} "
              f"{r['cpu_best_us']:8.1f}  {', '.join(f'{x:6.1f}x' for x in ratios):>25s}  "
              f"{r['max_hand_err_m'] * 1e3:7.4f}  {r['max_feet_drift_m'] * 1e6:5.2f}/"
              f"{r['max_feet_drift_rad'] * 1e6:<6.2f}  {r['max_com_err_m'] * 1e6:6.3f}  "
              f"{r['max_limit_violation_rad']:+.0e}  {d:.1e}, {d_dq:.1e} rad")
        out[key] = {k: v for k, v in r.items() if isinstance(v, (float, str))}
        out[key].update(first_errors_vs_placo=d, first_dq_vs_placo_rad=d_dq,
                        over_placo=dict(zip(("wall", "cpu", "best"), ratios, strict=True)))
    return out
