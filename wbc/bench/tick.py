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
:mod:`wbc.native`, the default; the JSON keys ``wbc_basic``, ``wbc_paper_1pt``,
``wbc_paper_8pt``) and on the Python reference (``wbc_python_*``), same
problem, same tick.  ``wbc_points_*`` is the fully native tick from the
obstacle points (``NativeEngine.solve_points``: the closest-pair query inside,
no pair objects in Python), to compare with ``median_us + distance_us``.
``wbc_rollout_basic`` is case 1 with the loop kept in C++
(``NativeEngine.rollout``: the targets handed over as one array, every tick's
target update, solve and integration inside one call), timed per tick as the
call's duration over its ticks, in batches of 100 ticks.

The targets of issue 15 are printed as ratios: the basic tick against placo's,
the paper's stack with one point against 1.5 x placo's basic tick, and every
native case's p99 against 2 x its median.

``placo_basic_query`` is placo's basic tick with the paper case's between-tick
work before each tick, untimed (:func:`paper_query`: ``robot.update`` and
``closest_pairs`` in Python, ~120 µs): ``wbc_paper_*`` are timed right after
that query, ``placo_basic`` in its own near-tight loop, and on this machine
(2 shared vCPUs) any tick timed after ~100 µs of other work is slower and has
a longer tail, placo's as wbc's (docs/core.md, "The tail").  The ratios are
printed against both placo figures; nothing is left out of either tick.

Figures are medians and 99th percentiles over the timed ticks (µs), after
warm-up, with the garbage collector paused in the timed loop; beside them the
ticks' thread CPU time (``cpu``: its median, ``best``: the median of the quietest
100 consecutive ticks, :func:`wbc.bench.peers.cpu_figures`), so that a loaded
machine's figures stay comparable; the ratios are given on the three clocks.  This is a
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


def _stats(ns: list[int], cpu_ns: list[int] | None = None) -> dict[str, float]:
    t = np.asarray(ns, dtype=float) / 1e3
    out = {"median_us": float(np.median(t)), "p99_us": float(np.percentile(t, 99))}
    if cpu_ns is not None:
        out.update(peers.cpu_figures(cpu_ns))
    return out


def _circle(T0: pin.SE3, k: int, dt: float) -> tuple[pin.SE3, np.ndarray]:
    w = 2.0 * np.pi / peers.PERIOD
    t = k * dt
    p = T0.translation + peers.RADIUS * np.array([0.0, np.cos(w * t), np.sin(w * t)])
    v = peers.RADIUS * w * np.array([0.0, -np.sin(w * t), np.cos(w * t)])
    return pin.SE3(T0.rotation.copy(), p), np.r_[v, 0.0, 0.0, 0.0]


def run_wbc_basic(n_ticks: int, warmup: int = peers.WARMUP, engine: str = "native") -> dict:
    stack, pose, q = _basic_stack(engine)
    robot, dt = stack.robot, stack.dt
    T0 = pin.SE3(robot.ee_pose())
    Ts = peers.targets(T0, warmup + n_ticks)
    times, cpu, pos = [], [], []
    pc, tc = time.perf_counter_ns, time.thread_time_ns
    gc.collect()
    gc.disable()
    try:
        for k, T in enumerate(Ts):
            t0, c0 = pc(), tc()
            pose.set_target(T)
            q = q + stack.solve(q) * dt
            c1, t1 = tc(), pc()
            if k >= warmup:
                times.append(t1 - t0)
                cpu.append(c1 - c0)
                robot.update(q)
                pos.append(float(np.linalg.norm(robot.ee_pose().translation - T.translation)))
    finally:
        gc.enable()
    k0 = max(0, int(round(peers.TRANSIENT / dt)) - warmup)
    return {**_stats(times, cpu), "max_pos_err_m": float(max(pos[k0:])), "q_final": q}


def run_wbc_rollout(n_ticks: int, warmup: int = peers.WARMUP, batch: int = 100) -> dict:
    """Case 1 with the loop in C++: ``NativeEngine.rollout`` over batches of
    ``batch`` ticks (the same targets, the same stack); per-tick figures are each
    batch's duration over its ticks."""
    stack, pose, q = _basic_stack("native")
    robot = stack.robot
    T0 = pin.SE3(robot.ee_pose())
    Ts = np.array([T.homogeneous for T in peers.targets(T0, warmup + n_ticks)])
    nat = stack._native
    q = nat.rollout(q, Ts[:warmup])[0][-1]
    times, cpu = [], []
    pc, tc = time.perf_counter_ns, time.thread_time_ns
    gc.collect()
    gc.disable()
    try:
        for k in range(warmup, warmup + n_ticks, batch):
            t0, c0 = pc(), tc()
            Q, _, ok = nat.rollout(q, Ts[k:k + batch])
            c1, t1 = tc(), pc()
            q = Q[-1]
            times.extend([(t1 - t0) / len(ok)] * len(ok))
            cpu.extend([(c1 - c0) / len(ok)] * len(ok))
    finally:
        gc.enable()
    robot.update(q)
    err = float(np.linalg.norm(robot.ee_pose().translation - peers.targets(
        T0, warmup + n_ticks)[-1].translation))
    return {**_stats(times, cpu), "final_pos_err_m": err, "q_final": q}


def _basic_stack(engine: str):
    """Case 1's stack at the bench's start posture: (stack, its pose task, q)."""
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
                  HierarchicalSolver(robot.nv), dt, engine=engine)
    return stack, pose, q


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
    if stack.engine != engine:
        raise RuntimeError(f"the {engine} engine is not available here")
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
    times, cpu, dist_times, n_active = [], [], [], []
    pc, tc = time.perf_counter_ns, time.thread_time_ns
    gc.collect()
    gc.disable()
    try:
        for k in range(warmup + n_ticks):
            T, v = _circle(T0, k, dt)
            if points:
                t0 = t1 = pc()
                c1 = tc()
                stack.pose.set_target(T, v)
                q = q + native.solve_points(q, obstacles, max_distance=L_max,
                                            max_pairs=n_points) * dt
                c2, t2 = tc(), pc()
                n = n_points
            else:
                robot.update(q)
                t0 = pc()
                pairs = robot.capsules.closest_pairs(obstacles, max_distance=L_max)[:n_points]
                t1, c1 = pc(), tc()
                stack.pose.set_target(T, v)
                q = q + stack.solve(q, pairs) * dt
                c2, t2 = tc(), pc()
                n = len(pairs)
            if k >= warmup:
                dist_times.append(t1 - t0)
                times.append(t2 - t1)
                cpu.append(c2 - c1)
                n_active.append(n)
    finally:
        gc.enable()
    return {**_stats(times, cpu), "distance_us": _stats(dist_times)["median_us"],
            "active_points_mean": float(np.mean(n_active)), "q_final": q}


def paper_query(n_points: int = 1):
    """The paper case's work between two ticks as a callable (for
    ``placo_basic_query``): ``robot.update(q)`` and ``CapsuleModel.closest_pairs``
    over its obstacle points, on a robot of its own at the start posture."""
    stack, _, obstacles = _paper_setup("native", n_points)
    robot, L_max, q = stack.robot, stack.repulsion.L_max, peers.Q0.copy()

    def query() -> list:
        robot.update(q)
        return robot.capsules.closest_pairs(obstacles, max_distance=L_max)[:n_points]

    return query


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
    (``pose.set_target``; the call and its arguments, the pairs read, the
    results reported) and, inside the C++ call, kinematics, reading the task
    objects + β + limits, task rows and the levels' solve (the engine's own
    clock, :meth:`NativeEngine.profile`)."""
    stack, T0, obstacles = _paper_setup("native", n_points)
    native = stack._native
    native.profile()
    eng = native._eng
    robot = stack.robot
    q = peers.Q0.copy()
    pc = time.perf_counter_ns
    names = ("pose.set_target", "call and arguments", "kinematics",
             "task sync + beta + limits", "task rows", "QP levels")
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


def _row(name: str, r: dict, notes: str = "") -> str:
    return (f"{name:22s} {r['median_us']:8.1f} {r['p99_us']:8.1f} {r['cpu_median_us']:8.1f} "
            f"{r['cpu_best_us']:8.1f}   {notes}").rstrip()


def run(quick: bool = False) -> dict:
    n = 500 if quick else 5000
    out: dict = {}
    wb = run_wbc_basic(n, engine="native")
    pl = peers.run_placo(n)
    plq = peers.run_placo(n, between=paper_query(1))
    wr = run_wbc_rollout(n)
    wbp = run_wbc_basic(n, engine="python")
    pk = peers.run_pink(n)
    keep = ("median_us", "p99_us", "cpu_median_us", "cpu_best_us")
    out["wbc_basic"] = {k: wb[k] for k in keep}
    out["wbc_rollout_basic"] = {k: wr[k] for k in keep}
    out["wbc_python_basic"] = {k: wbp[k] for k in keep}
    out["pink_basic"] = {k: pk[k] for k in keep}
    out["placo_basic"] = {k: pl[k] for k in keep}
    out["placo_basic_query"] = {k: plq[k] for k in keep}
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
          "wbc = the native engine, wbc_python = the Python reference; cpu: the ticks' "
          "median thread CPU time, best: that of the quietest 100 ticks)")
    print(f"{'case':22s} {'median':>8s} {'p99':>8s} {'cpu':>8s} {'best':>8s}   notes")
    print(_row("wbc_basic", wb, f"max EE error {wb['max_pos_err_m'] * 1e3:.4f} mm after "
               f"{peers.TRANSIENT} s; python/native {wbp['median_us'] / wb['median_us']:.1f}x"))
    print(_row("wbc_python_basic", wbp, f"final q differs from native by {agree_py:.1e} rad"))
    print(_row("pink_basic", pk, f"pink/wbc {pk['median_us'] / wb['median_us']:.1f}x  "
               f"(final q differ by {agree:.1e} rad)"))
    print(_row("placo_basic", pl, f"wbc/placo {wb['median_us'] / pl['median_us']:.2f}x"))
    print(_row("placo_basic_query", plq, "placo's tick after the paper case's Python query "
               "(untimed, as wbc_paper_*'s)"))
    print(_row("wbc_rollout_basic", wr, "the loop in C++ (NativeEngine.rollout); final EE "
               f"error {wr['final_pos_err_m'] * 1e3:.4f} mm; rollout/placo "
               f"{wr['median_us'] / pl['median_us']:.2f}x"))
    for pts in (1, 8):
        r, rp = paper[f"wbc_paper_{pts}pt"], paper[f"wbc_python_paper_{pts}pt"]
        rq = paper[f"wbc_points_{pts}pt"]
        print(_row(f"wbc_paper_{pts}pt", r, f"closest pairs {r['distance_us']:.1f} µs apart; "
                   f"{r['active_points_mean']:.1f} active points; "
                   f"python/native {rp['median_us'] / r['median_us']:.1f}x"))
        print(_row(f"wbc_python_paper_{pts}pt", rp))
        print(_row(f"wbc_points_{pts}pt", rq, "closest pairs inside (vs "
                   f"{r['median_us'] + r['distance_us']:.1f} µs for pairs + tick)"))
    p1 = paper["wbc_paper_1pt"]
    ratios = {}
    for clock, key in (("", "median_us"), ("cpu ", "cpu_median_us"), ("best ", "cpu_best_us")):
        ratios[f"{clock}basic/placo"] = wb[key] / pl[key]
        ratios[f"{clock}paper_1pt/placo_basic"] = p1[key] / pl[key]
        ratios[f"{clock}paper_1pt/placo_basic_query"] = p1[key] / plq[key]
    ratios.update({f"{k}_p99/median": r["p99_us"] / r["median_us"] for k, r in
                   (("wbc_basic", wb), ("wbc_rollout_basic", wr), ("placo_basic", pl),
                    ("placo_basic_query", plq),
                    *((k, paper[k]) for k in paper if not k.startswith("wbc_python")))})
    out["ratios"] = ratios
    print("issue 15's targets: basic/placo {:.2f} (cpu {:.2f}, best {:.2f}; <= 1); paper 1pt / "
          "placo basic {:.2f} (cpu {:.2f}, best {:.2f}; <= 1.5); p99/median {} (each <= 2)".format(
              ratios["basic/placo"], ratios["cpu basic/placo"], ratios["best basic/placo"],
              ratios["paper_1pt/placo_basic"], ratios["cpu paper_1pt/placo_basic"],
              ratios["best paper_1pt/placo_basic"],
              ", ".join(f"{k.removesuffix('_p99/median')} {v:.2f}" for k, v in ratios.items()
                        if k.endswith("p99/median") and not k.startswith("placo"))))
    print("  both ticks after the same Python query: paper 1pt / placo_basic_query {:.2f} "
          "(cpu {:.2f}, best {:.2f}); placo's own p99/median {:.2f}, after the query {:.2f}".format(
              ratios["paper_1pt/placo_basic_query"], ratios["cpu paper_1pt/placo_basic_query"],
              ratios["best paper_1pt/placo_basic_query"], ratios["placo_basic_p99/median"],
              ratios["placo_basic_query_p99/median"]))
    bd = breakdown(n // 2)
    out["paper_1pt_breakdown_us"] = bd
    print("where a Python paper-stack tick (1 point) goes, median µs: "
          + ", ".join(f"{k} {v:.1f}" for k, v in bd.items()))
    for pts in (1, 8):
        nb = native_breakdown(n // 2, pts)
        out[f"native_paper_{pts}pt_breakdown_us"] = nb
        print(f"where a native paper-stack tick ({pts} point{'s' if pts > 1 else ''}) goes, "
              "median µs: " + ", ".join(f"{k} {v:.1f}" for k, v in nb.items()))
    from wbc.bench import wholebody  # the humanoid case, its own table
    out["wholebody"] = wholebody.run(quick)
    out["machine"] = machine_reference(out, n)
    return out


def machine_reference(out: dict, n: int) -> dict[str, dict[str, float]]:
    """Beside the p99 / median of the cases that miss issue 15's 2x on this
    machine, that of a fixed computation of the same median in the same loop
    (:mod:`wbc.bench.machine`): after the same Python query for ``wbc_paper_*``,
    back to back for the whole body (its ticks' count).  Prints the rows."""
    from wbc.bench import machine

    wb = out["wholebody"]
    cases = {f"wbc_paper_{p}pt": (out[f"wbc_paper_{p}pt"], n, paper_query(p)) for p in (1, 8)}
    if "wbc_wholebody" in wb:
        cases["wbc_wholebody"] = (wb["wbc_wholebody"], int(wb["n_ticks"]), None)
    ref = {}
    print("the machine's own tail: a fixed matmul (no allocation, one BLAS thread) of each "
          "case's median, timed in the case's loop; µs, wall")
    print(f"{'like':22s} {'median':>8s} {'p99':>8s} {'p99/med':>8s}   the case's p99/median")
    for key, (r, ticks, between) in cases.items():
        m = machine.fixed_work(r["median_us"], ticks, between)
        ref[key] = m
        loop = "after the query" if between else "back to back"
        print(f"{key:22s} {m['median_us']:8.1f} {m['p99_us']:8.1f} {m['p99/median']:8.2f}   "
              f"{r['p99_us'] / r['median_us']:.2f}  ({loop}, {ticks} ticks, matmul n={m['n']:.0f})")
    return ref
