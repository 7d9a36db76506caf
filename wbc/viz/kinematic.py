"""The kinematic demo of the core as snapshots, from its ``log.npz``.

:func:`wbc.demo.run_kinematic_demo` integrates a kinematic Baxter arm without a
simulated world, in about a second.  :func:`demo_run` reads the log it wrote
and rebuilds what a view needs: the joint angles, the EE path and target, β,
and the spherical obstacle of the job (``wbc.demo.obstacle_position``) with
the closest robot-obstacle pair of each instant.  :func:`play` then feeds the
snapshots to the sinks, at the pace of the simulated clock for a live view.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from wbc.viz.feed import Sink
from wbc.viz.snapshot import BodySpec, Pair, RunInfo, Snapshot


def demo_run(log_path: str | Path, stack: str | Path | None = None, fps: float = 30.0
             ) -> tuple[RunInfo, list[Snapshot]]:
    """The kinematic demo's run and its snapshots (``fps`` per simulated second)."""
    from wbc import demo
    from wbc.stack import load_stack

    L = np.load(log_path)
    st = load_stack(stack or demo.ROOT / "tasks" / "avoid.yaml")
    robot = st.robot
    robot.update(robot.neutral())
    elbow0 = robot.frame_pose(robot.frame_id("right_lower_elbow")).translation.copy()
    t = L["t"]
    dt = float(t[1] - t[0]) if len(t) > 1 else 0.01
    every = max(1, int(round(1.0 / (fps * dt))))
    rep = st.repulsion
    info = RunInfo(label="kinematic demo of the core", kind="kinematic",
                   bodies=[BodySpec("obstacle", "sphere", (demo.OBSTACLE_RADIUS,),
                                    (0.85, 0.65, 0.55, 1.0))],
                   path=np.asarray(L["ee_ref"], float),
                   L_min=float(rep.L_min) if rep else 0.1, L_max=float(rep.L_max) if rep else 0.3)
    snaps = []
    for k in range(0, len(t), every):
        q = np.asarray(L["q"][k], float)
        c = demo.obstacle_position(float(t[k]), elbow0)
        robot.update(q)
        pairs = robot.capsules.closest_pairs(demo.sphere_points(c, demo.OBSTACLE_RADIUS),
                                             max_distance=1.0)
        T = np.eye(4)
        T[:3, 3] = c
        snaps.append(Snapshot(
            t=float(t[k]), q=q, bodies={"obstacle": T}, x_d=np.asarray(L["ee_ref"][k], float),
            offset=np.zeros(3), ee=np.asarray(L["ee"][k], float),
            pad=robot.ee_pose().homogeneous.copy(), beta=float(L["beta"][k]),
            pairs=[Pair(p.p_robot.copy(), p.p_obstacle.copy(), float(p.distance), p.link)
                   for p in sorted(pairs, key=lambda p: p.distance)]))
    return info, snaps


def play(info: RunInfo, snaps: Sequence[Snapshot], sinks: Sequence[Sink],
         realtime: bool = False, speed: float = 1.0) -> None:
    """Feed a recorded run to ``sinks``; ``realtime`` paces it to the wall clock
    (``speed`` times faster)."""
    sinks = [s for s in sinks if s is not None]
    for s in sinks:
        s.begin_run(info)
    if not snaps:
        return
    wall0, t0 = time.perf_counter(), snaps[0].t
    for snap in snaps:
        if realtime:
            ahead = (snap.t - t0) / speed - (time.perf_counter() - wall0)
            if ahead > 0:
                time.sleep(ahead)
        for s in sinks:
            if s.wants(snap.t):
                s.show(snap)
