"""``wbc bench tick``: time one control tick, wbc beside pink and placo.

Cases (Baxter right arm, EE target on a 5 cm circle, 1 revolution per 2 s,
dt = 0.01 s; see :mod:`wbc.bench.peers` for the problem and what pink's and
placo's ticks contain):

1. ``*_basic``: the problem pink and placo solve: EE pose + a light posture
   task (weight 1e-6, i.e. pink's cost 1e-3) in one soft level, joint position
   and velocity limits hard; dead-beat gains (1/dt) as pink's and placo's.
   wbc's tick: ``pose.set_target``; ``stack.solve(q)`` (kinematics update, task
   rows, limits, QP); ``q += q' dt``.
2. ``wbc_paper_1pt`` / ``wbc_paper_8pt``: the paper's two-level stack
   (``tasks/avoid.yaml``) with one active collision point (the nearest pair),
   or eight (one per link with a capsule, each within ``L_max``).  The tick is the same; the
   closest-pair query that feeds it (``CapsuleModel.closest_pairs`` over the
   obstacle points) is timed apart as ``distance_us``.

Engines: every wbc case runs twice, on the compiled tick (``native``,
:mod:`wbc.native`; the JSON keys ``wbc_basic``, ``wbc_paper_1pt``,
``wbc_paper_8pt``) and on the Python reference (``wbc_python_*``), same
problem, same tick.  ``wbc_points_*`` is the fully native tick from the
obstacle points (``NativeEngine.solve_points``: the closest-pair query inside,
no pair objects in Python), to compare with ``median_us + distance_us``.

Figures are medians and 99th percentiles over the timed ticks (µs), after
warm-up, with the garbage collector paused in the timed loop.  This is a
benchmark: it prints figures and asserts nothing.
"""

from __future__ import annotations

import gc
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

from wbc.bench import peers

ROOT = Path(__file__).resolve().parents[2]


def _stats(ns: list[int]) -> dict[str, float]:
    t = np.asarray(ns, dtype=float) / 1e3
    return {"median_us": float(np.median(t)), "p99_us": float(np.percentile(t, 99))}


def _circle(T0: pin.SE3, k: int, dt: float) -> tuple[pin.SE3, np.ndarray]:
    w = 2.0 * np.pi / peers.PERIOD
    t = k * dt
    p = T0.translation + peers.RADIUS * np.array([0.0, np.cos(w * t), np.sin(w * t)])
    v = peers.RADIUS * w * np.array([0.0, -np.sin(w * t), np.cos(w * t)])
    return pin.SE3(T0.rotation.copy(), p), np.r_[v, 0.0, 0.0, 0.0]


def run_wbc_basic(n_ticks: int, warmup: int = peers.WARMUP, engine: str = "native") -> dict:
    from wbc.limits import JointPositionLimit, JointVelocityLimit
    from wbc.qp import HierarchicalSolver
    from wbc.robot import load_robot
    from wbc.stack import Stack, WeightedTask
    from wbc.tasks import PoseTask, PostureTask

    dt = peers.DT
    robot = load_robot(ROOT / "robots" / "baxter.yaml")
    q = peers.Q0.copy()
    robot.update(q)
    pose = PoseTask(robot, "right_gripper", gain=1.0 / dt)
    posture = PostureTask(robot, robot.joint_names, gain=1.0 / dt, reference=q.copy())
    stack = Stack(robot, [[WeightedTask(pose), WeightedTask(posture, peers.POSTURE_COST ** 2)]],
                  [JointPositionLimit(robot), JointVelocityLimit(robot)],
                  HierarchicalSolver(robot.nv), dt)
    stack.use_engine(engine)
    T0 = pin.SE3(robot.ee_pose())
    Ts = peers.targets(T0, warmup + n_ticks)
    times, pos = [], []
    pc = time.perf_counter_ns
    gc.collect()
    gc.disable()
    try:
        for k, T in enumerate(Ts):
            t0 = pc()
            pose.set_target(T)
            q = q + stack.solve(q) * dt
            t1 = pc()
            if k >= warmup:
                times.append(t1 - t0)
                robot.update(q)
                pos.append(float(np.linalg.norm(robot.ee_pose().translation - T.translation)))
    finally:
        gc.enable()
    k0 = max(0, int(round(peers.TRANSIENT / dt)) - warmup)
    return {**_stats(times), "max_pos_err_m": float(max(pos[k0:])), "q_final": q}


def _obstacles(robot, n_points: int) -> np.ndarray:
    """Points ~0.15 m from the capsules of ``n_points`` links, at the start posture."""
    robot.update(peers.Q0)
    caps = robot.capsules
    A, B = caps.world_segments()
    pts = []
    order = ["right_lower_elbow", "right_upper_forearm", "right_upper_elbow",
             "right_lower_forearm", "right_wrist", "right_lower_shoulder",
             "right_upper_shoulder", "right_gripper_base_link"]
    for link in order[:n_points]:
        i = caps.links.index(link)
        mid = 0.5 * (A[i] + B[i])
        pts.append(mid + np.array([0.0, 0.0, -(caps.radius[i] + 0.15)]))
    return np.array(pts)


def _paper_setup(engine: str, n_points: int):
    """The paper's stack (tasks/avoid.yaml) on ``engine`` at the bench's start
    posture: (stack, the EE's start pose, the obstacle points)."""
    from wbc.stack import load_stack

    stack = load_stack(ROOT / "tasks" / "avoid.yaml")
    stack.use_engine(engine)
    robot = stack.robot
    robot.update(peers.Q0.copy())
    return stack, pin.SE3(robot.ee_pose()), _obstacles(robot, n_points)


def run_wbc_paper(n_points: int, n_ticks: int, warmup: int = peers.WARMUP,
                  engine: str = "native", points: bool = False) -> dict:
    """The paper's stack.  ``points``: the native tick straight from the obstacle
    points (``NativeEngine.solve_points``: the closest pairs computed inside and
    timed with the tick; ``distance_us`` is then 0)."""
    stack, T0, obstacles = _paper_setup(engine, n_points)
    native = stack._native
    robot = stack.robot
    dt = stack.dt
    q = peers.Q0.copy()
    L_max = stack.repulsion.L_max
    times, dist_times, n_active = [], [], []
    pc = time.perf_counter_ns
    gc.collect()
    gc.disable()
    try:
        for k in range(warmup + n_ticks):
            T, v = _circle(T0, k, dt)
            if points:
                t0 = t1 = pc()
                stack.pose.set_target(T, v)
                q = q + native.solve_points(q, obstacles, max_distance=L_max,
                                            max_pairs=n_points) * dt
                t2 = pc()
                n = n_points
            else:
                robot.update(q)
                t0 = pc()
                pairs = robot.capsules.closest_pairs(obstacles, max_distance=L_max)[:n_points]
                t1 = pc()
                stack.pose.set_target(T, v)
                q = q + stack.solve(q, pairs) * dt
                t2 = pc()
                n = len(pairs)
            if k >= warmup:
                dist_times.append(t1 - t0)
                times.append(t2 - t1)
                n_active.append(n)
    finally:
        gc.enable()
    return {**_stats(times), "distance_us": _stats(dist_times)["median_us"],
            "active_points_mean": float(np.mean(n_active)), "q_final": q}


def breakdown(n_ticks: int, n_points: int = 1, warmup: int = 100) -> dict[str, float]:
    """Where a paper-stack tick goes: the median µs of each step of ``Stack.solve``
    (kinematics, β, limits, the task rows of each level, the QP levels)."""
    stack, T0, obstacles = _paper_setup("python", n_points)
    robot = stack.robot
    q = peers.Q0.copy()
    ctx = stack._ctx
    pc = time.perf_counter_ns
    acc: dict[str, list[int]] = {k: [] for k in ("kinematics", "beta", "limits", "task rows",
                                                  "QP levels")}
    gc.disable()
    try:
        for k in range(warmup + n_ticks):
            T, v = _circle(T0, k, stack.dt)
            robot.update(q)
            pairs = robot.capsules.closest_pairs(obstacles, max_distance=0.3)[:n_points]
            stack.pose.set_target(T, v)
            t0 = pc()
            robot.update(q)
            t1 = pc()
            b = stack.beta(pairs)
            t2 = pc()
            ctx.pairs, ctx.beta, ctx.q_ref = pairs, b, None
            ctx.set_higher(None)
            cons, _ = stack.constraints(ctx)
            t3 = pc()
            levels = stack.level_problems(ctx)
            t4 = pc()
            x = stack.solver.solve(levels, cons)
            t5 = pc()
            q = q + x * stack.dt
            if k >= warmup:
                for name, d in zip(acc, (t1 - t0, t2 - t1, t3 - t2, t4 - t3, t5 - t4),
                                   strict=True):
                    acc[name].append(d)
    finally:
        gc.enable()
    return {k: float(np.median(v)) / 1e3 for k, v in acc.items()}


def native_breakdown(n_ticks: int, n_points: int = 1, warmup: int = 100) -> dict[str, float]:
    """Where a native paper-stack tick goes (median µs): the Python side
    (``pose.set_target``; the call, its arguments and the engine reading the
    task objects) and, inside the C++ call, kinematics, β + limits, task rows
    and the levels' solve (the engine's own clock)."""
    stack, T0, obstacles = _paper_setup("native", n_points)
    native = stack._native
    eng = native._eng
    robot = stack.robot
    q = peers.Q0.copy()
    pc = time.perf_counter_ns
    names = ("pose.set_target", "call, arguments + task sync", "kinematics",
             "beta + limits", "task rows", "QP levels")
    acc: dict[str, list[float]] = {k: [] for k in names}
    gc.disable()
    try:
        for k in range(warmup + n_ticks):
            T, v = _circle(T0, k, stack.dt)
            robot.update(q)
            pairs = robot.capsules.closest_pairs(obstacles, max_distance=0.3)[:n_points]
            t0 = pc()
            stack.pose.set_target(T, v)
            t1 = pc()
            x = eng.solve(q, pairs, None)
            t2 = pc()
            q = q + x * stack.dt
            if k >= warmup:
                inside = eng.timings
                vals = ((t1 - t0) / 1e3, (t2 - t1) / 1e3 - sum(inside), *inside)
                for name, d in zip(names, vals, strict=True):
                    acc[name].append(d)
    finally:
        gc.enable()
    return {k: float(np.median(v)) for k, v in acc.items()}


def run(quick: bool = False) -> dict:
    n = 500 if quick else 5000
    out: dict = {}
    wb = run_wbc_basic(n, engine="native")
    wbp = run_wbc_basic(n, engine="python")
    pk = peers.run_pink(n)
    pl = peers.run_placo(n)
    keep = ("median_us", "p99_us")
    out["wbc_basic"] = {k: wb[k] for k in keep}
    out["wbc_python_basic"] = {k: wbp[k] for k in keep}
    out["pink_basic"] = {k: pk[k] for k in keep}
    out["placo_basic"] = {k: pl[k] for k in keep}
    paper = {}
    for pts in (1, 8):
        paper[f"wbc_paper_{pts}pt"] = run_wbc_paper(pts, n, engine="native")
        paper[f"wbc_python_paper_{pts}pt"] = run_wbc_paper(pts, n, engine="python")
        paper[f"wbc_points_{pts}pt"] = run_wbc_paper(pts, n, engine="native", points=True)
    for key, r in paper.items():
        out[key] = {k: r[k] for k in (*keep, "distance_us")}
    from wbc.qp.proxsuite_import import build_name

    out["proxsuite_build"] = build_name()
    agree = float(np.max(np.abs(wb["q_final"] - pk["q_final"])))
    agree_py = float(np.max(np.abs(wb["q_final"] - wbp["q_final"])))
    print(f"tick benchmark ({n} timed ticks each; µs per tick; proxsuite build {build_name()}; "
          "wbc = the native engine, wbc_python = the Python reference)")
    print(f"{'case':22s} {'median':>8s} {'p99':>8s}   notes")
    print(f"{'wbc_basic':22s} {wb['median_us']:8.1f} {wb['p99_us']:8.1f}   max EE error "
          f"{wb['max_pos_err_m'] * 1e3:.4f} mm after {peers.TRANSIENT} s; "
          f"python/native {wbp['median_us'] / wb['median_us']:.1f}x")
    print(f"{'wbc_python_basic':22s} {wbp['median_us']:8.1f} {wbp['p99_us']:8.1f}   "
          f"final q differs from native by {agree_py:.1e} rad")
    print(f"{'pink_basic':22s} {pk['median_us']:8.1f} {pk['p99_us']:8.1f}   "
          f"pink/wbc {pk['median_us'] / wb['median_us']:.1f}x  "
          f"(final q differ by {agree:.1e} rad)")
    print(f"{'placo_basic':22s} {pl['median_us']:8.1f} {pl['p99_us']:8.1f}   "
          f"wbc/placo {wb['median_us'] / pl['median_us']:.1f}x")
    for pts in (1, 8):
        r, rp = paper[f"wbc_paper_{pts}pt"], paper[f"wbc_python_paper_{pts}pt"]
        rq = paper[f"wbc_points_{pts}pt"]
        print(f"{f'wbc_paper_{pts}pt':22s} {r['median_us']:8.1f} {r['p99_us']:8.1f}   "
              f"closest pairs {r['distance_us']:.1f} µs apart; "
              f"{r['active_points_mean']:.1f} active points; "
              f"python/native {rp['median_us'] / r['median_us']:.1f}x")
        print(f"{f'wbc_python_paper_{pts}pt':22s} {rp['median_us']:8.1f} {rp['p99_us']:8.1f}")
        print(f"{f'wbc_points_{pts}pt':22s} {rq['median_us']:8.1f} {rq['p99_us']:8.1f}   "
              f"closest pairs inside (vs {r['median_us'] + r['distance_us']:.1f} µs "
              "for pairs + tick)")
    bd = breakdown(n // 2)
    out["paper_1pt_breakdown_us"] = bd
    print("where a Python paper-stack tick (1 point) goes, median µs: "
          + ", ".join(f"{k} {v:.1f}" for k, v in bd.items()))
    for pts in (1, 8):
        nb = native_breakdown(n // 2, pts)
        out[f"native_paper_{pts}pt_breakdown_us"] = nb
        print(f"where a native paper-stack tick ({pts} point{'s' if pts > 1 else ''}) goes, "
              "median µs: " + ", ".join(f"{k} {v:.1f}" for k, v in nb.items()))
    return out
