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


def run_wbc_basic(n_ticks: int, warmup: int = peers.WARMUP) -> dict:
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


def run_wbc_paper(n_points: int, n_ticks: int, warmup: int = peers.WARMUP) -> dict:
    from wbc.stack import load_stack

    stack = load_stack(ROOT / "tasks" / "avoid.yaml")
    robot = stack.robot
    dt = stack.dt
    q = peers.Q0.copy()
    robot.update(q)
    T0 = pin.SE3(robot.ee_pose())
    obstacles = _obstacles(robot, n_points)
    L_max = stack.repulsion.L_max
    times, dist_times, n_active = [], [], []
    pc = time.perf_counter_ns
    gc.collect()
    gc.disable()
    try:
        for k in range(warmup + n_ticks):
            T, v = _circle(T0, k, dt)
            robot.update(q)
            t0 = pc()
            pairs = robot.capsules.closest_pairs(obstacles, max_distance=L_max)[:n_points]
            t1 = pc()
            stack.pose.set_target(T, v)
            q = q + stack.solve(q, pairs) * dt
            t2 = pc()
            if k >= warmup:
                dist_times.append(t1 - t0)
                times.append(t2 - t1)
                n_active.append(len(pairs))
    finally:
        gc.enable()
    return {**_stats(times), "distance_us": _stats(dist_times)["median_us"],
            "active_points_mean": float(np.mean(n_active)), "q_final": q}


def breakdown(n_ticks: int, n_points: int = 1, warmup: int = 100) -> dict[str, float]:
    """Where a paper-stack tick goes: the median µs of each step of ``Stack.solve``
    (kinematics, β, limits, the task rows of each level, the QP levels)."""
    from wbc.stack import load_stack

    stack = load_stack(ROOT / "tasks" / "avoid.yaml")
    robot = stack.robot
    q = peers.Q0.copy()
    robot.update(q)
    T0 = pin.SE3(robot.ee_pose())
    obstacles = _obstacles(robot, n_points)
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


def run(quick: bool = False) -> dict:
    n = 500 if quick else 5000
    out = {}
    wb = run_wbc_basic(n)
    pk = peers.run_pink(n)
    pl = peers.run_placo(n)
    out["wbc_basic"] = {k: wb[k] for k in ("median_us", "p99_us")}
    out["pink_basic"] = {"median_us": pk["median_us"], "p99_us": pk["p99_us"]}
    out["placo_basic"] = {"median_us": pl["median_us"], "p99_us": pl["p99_us"]}
    p1 = run_wbc_paper(1, n)
    p8 = run_wbc_paper(8, n)
    out["wbc_paper_1pt"] = {k: p1[k] for k in ("median_us", "p99_us", "distance_us")}
    out["wbc_paper_8pt"] = {k: p8[k] for k in ("median_us", "p99_us", "distance_us")}
    from wbc.qp.proxsuite_import import build_name

    out["proxsuite_build"] = build_name()
    agree = float(np.max(np.abs(wb["q_final"] - pk["q_final"])))
    print(f"tick benchmark ({n} timed ticks each; µs per tick; proxsuite build {build_name()})")
    print(f"{'case':16s} {'median':>8s} {'p99':>8s}   notes")
    print(f"{'wbc_basic':16s} {wb['median_us']:8.1f} {wb['p99_us']:8.1f}   max EE error "
          f"{wb['max_pos_err_m'] * 1e3:.4f} mm after {peers.TRANSIENT} s")
    print(f"{'pink_basic':16s} {pk['median_us']:8.1f} {pk['p99_us']:8.1f}   "
          f"wbc/pink {wb['median_us'] / pk['median_us']:.2f}x  (final q differ by {agree:.1e} rad)")
    print(f"{'placo_basic':16s} {pl['median_us']:8.1f} {pl['p99_us']:8.1f}   "
          f"wbc/placo {wb['median_us'] / pl['median_us']:.2f}x")
    for name, r in (("wbc_paper_1pt", p1), ("wbc_paper_8pt", p8)):
        print(f"{name:16s} {r['median_us']:8.1f} {r['p99_us']:8.1f}   closest pairs "
              f"{r['distance_us']:.1f} µs apart; {r['active_points_mean']:.1f} active points")
    bd = breakdown(n // 2)
    out["paper_1pt_breakdown_us"] = bd
    print("where a paper-stack tick (1 point) goes, median µs: "
          + ", ".join(f"{k} {v:.1f}" for k, v in bd.items()))
    return out
