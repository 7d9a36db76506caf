"""``wbc bench perception``: time per frame, depth image to closest pairs (NOTES.md section 4).

Targets (issue 6): at 320x240 a median of at most 5 ms, at 640x480 at most
15 ms (the camera gives a frame every 33 ms; the controller must not wait on
it), on the project's 2-core machine; p99 reported too.

Scenes: ``scenarios/default.yaml`` (Baxter holding the box against the
partner's hands, the box's stand) plus a ball beside the elbow and a
forearm-like capsule crossing in front of the upper arm, moving over the run,
so every frame has two obstacle clusters, the robot, the box, the partner and
the stand to filter.  Frames are rendered by the world's camera (MuJoCo
offscreen, with the Kinect noise model) at ``FRAMES`` instants, at each
resolution; without headless OpenGL the synthetic ray caster
(:mod:`wbc.perception.synthetic`) draws the robot's capsules and the obstacles
instead (``source`` says which).  The config is ``tasks/perception.yaml``.

A timed call is :meth:`wbc.perception.pipeline.Perception.update` on one frame
with the joint configuration of its exposure (the frames are cycled); the
per-stage figures are medians of the pipeline's own stage timings, and
``pairs_at_us`` times the per-control-tick re-measurement of the last
obstacles at a new configuration.  Garbage collection is paused in the timed
loop.  A benchmark: it prints figures and asserts nothing.
"""

from __future__ import annotations

import copy
import gc
import time
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from wbc.interface import DepthFrame
from wbc.perception.pipeline import STAGES, Perception

ROOT = Path(__file__).resolve().parents[2]
CONFIG = ROOT / "tasks" / "perception.yaml"
FRAMES = 6
RESOLUTIONS = {"qvga": (320, 240), "vga": (640, 480)}
TARGET_MS = {"qvga": 5.0, "vga": 15.0}


def _scenario(width: int, height: int) -> dict[str, Any]:
    sc = yaml.safe_load((ROOT / "scenarios" / "default.yaml").read_text())
    sc = copy.deepcopy(sc)
    sc["camera"] = {**sc.get("camera", {}), "width": width, "height": height}
    sc["obstacles"] = [
        {"name": "ball", "shape": "sphere", "size": [0.05],
         "path": [{"t": 0.0, "pos": [0.30, -0.90, 0.30]}, {"t": 1.0, "pos": [0.25, -0.80, 0.25]}]},
        {"name": "forearm", "shape": "capsule", "size": [0.045, 0.12],
         "path": [{"t": 0.0, "pos": [0.45, -0.90, 0.60], "rpy": [1.2, 0.0, 0.0]},
                  {"t": 1.0, "pos": [0.40, -0.85, 0.55], "rpy": [1.2, 0.0, 0.0]}]}]
    sc["duration"] = 2.0
    return sc


def rendered_frames(width: int, height: int, n: int = FRAMES
                    ) -> list[tuple[DepthFrame, np.ndarray]]:
    """``n`` rendered frames (with their joint configurations) of the bench scene."""
    from wbc.world.scenario import scenario_from_dict
    from wbc.world.world import World

    w = World(scenario_from_dict(_scenario(width, height), ROOT / "scenarios" / "bench.yaml"))
    out = []
    try:
        for k in range(n):
            w.step_until(0.04 + k * 0.9 / max(n - 1, 1))
            f = w.robot.depth_frame()
            out.append((f, w.truth.joint_positions()))
    finally:
        w.close()
    return out


def synthetic_frames(perc: Perception, width: int, height: int, n: int = FRAMES
                     ) -> list[tuple[DepthFrame, np.ndarray]]:
    """The same scene drawn by the synthetic ray caster (no OpenGL needed)."""
    from wbc.perception import synthetic as syn

    sc = _scenario(width, height)
    q = np.array([sc["robot"]["q0"][j] for j in perc.robot.joint_names])
    K = syn.kinect(width, height, sc["camera"].get("fovy_deg", 45.0))
    pose = syn.look_at(sc["camera"]["pos"], sc["camera"]["look_at"])
    sf = perc.self_filter
    sf.update(q)
    A, B, r = sf.body_capsules_world()
    robot = syn.robot_capsules(sf.A, sf.B, sf.arm.radius) + syn.robot_capsules(A, B, r)
    rng = np.random.default_rng(0)
    out = []
    for k in range(n):
        s = k / max(n - 1, 1)
        ball = syn.Sphere(np.array([0.30, -0.90, 0.30]) + s * np.array([-0.05, 0.1, -0.05]), 0.05)
        z = syn.render(K, pose, [*robot, ball])
        d = syn.sensor(z, K, rng, sigma=0.0015, dropout=0.01)
        out.append((syn.frame(d, K, pose, t=k / 30.0, seq=k), q))
    return out


def _time(perc: Perception, frames: list[tuple[DepthFrame, np.ndarray]], n: int
          ) -> dict[str, Any]:
    for f, q in frames:                               # warm-up (caches, lattice)
        perc.update(f, q)
    totals, stages, counts = [], {s: [] for s in STAGES}, []
    pc = time.perf_counter
    gc.collect()
    gc.disable()
    try:
        for k in range(n):
            f, q = frames[k % len(frames)]
            t0 = pc()
            r = perc.update(f, q)
            totals.append(pc() - t0)
            for s in STAGES:
                stages[s].append(r.timings[s])
            counts.append(r.counts)
        f, q = frames[-1]
        r = perc.update(f, q)
        q2 = q + 0.01
        tt = []
        for _ in range(200):
            t0 = pc()
            perc.pairs_at(q2, r)
            tt.append(pc() - t0)
    finally:
        gc.enable()
    ms = 1e3 * np.asarray(totals)
    last = counts[-1]
    return {
        "median_ms": float(np.median(ms)), "p99_ms": float(np.percentile(ms, 99)),
        "stages_median_ms": {s: float(np.median(v)) for s, v in stages.items()},
        "pairs_at_us": float(np.median(tt) * 1e6),
        "points": {k: int(np.median([c[k] for c in counts])) for k in last},
        "clusters": int(np.median([c["clusters"] for c in counts])),
    }


def run(quick: bool = False) -> dict[str, Any]:
    from wbc.robot import load_robot

    n = 60 if quick else 600
    robot = load_robot(ROOT / "robots" / "baxter.yaml")
    out: dict[str, Any] = {"frames_timed": n, "config": str(CONFIG.relative_to(ROOT))}
    source = "rendered"
    per: dict[str, dict[str, Any]] = {}
    for name, (W, H) in RESOLUTIONS.items():
        perc = Perception(robot, CONFIG)
        try:
            frames = rendered_frames(W, H)
        except Exception as exc:  # noqa: BLE001 - any GL failure: fall back, and say so
            from wbc.world.camera import RendererUnavailable

            if not isinstance(exc, RendererUnavailable):
                raise
            source = "synthetic"
            frames = synthetic_frames(perc, W, H)
        r = _time(perc, frames, n)
        per[name] = r
        out[f"{name}_median_ms"] = r["median_ms"]
        out[f"{name}_p99_ms"] = r["p99_ms"]
        out[f"{name}_stages_median_ms"] = r["stages_median_ms"]
        out[f"{name}_pairs_at_us"] = r["pairs_at_us"]
        out[f"{name}_points"] = r["points"]
        out[f"{name}_clusters"] = r["clusters"]
    out["source"] = source
    print(f"perception benchmark: depth image -> closest pairs, {n} frames timed per "
          f"resolution ({source} frames, {CONFIG.name})")
    print(f"{'resolution':12s}{'median':>9s}{'p99':>9s}{'target':>9s}  "
          + "".join(f"{s:>12s}" for s in STAGES) + f"{'pairs_at':>10s}")
    for name, r in per.items():
        W, H = RESOLUTIONS[name]
        st = r["stages_median_ms"]
        print(f"{f'{W}x{H}':12s}{r['median_ms']:8.2f} {r['p99_ms']:8.2f} "
              f"{TARGET_MS[name]:7.1f}ms " + "".join(f"{st[s]:12.3f}" for s in STAGES)
              + f"{r['pairs_at_us']:8.0f}us")
    for name, r in per.items():
        p = r["points"]
        print(f"{name}: pixels {p['pixels']}, valid {p['valid']}, in ROI {p['cloud']}, voxels "
              f"{p['voxel']}, after self filter {p['self_filter']}, after exclusion "
              f"{p['exclusion']}, obstacle voxels {p['segment']}, clusters {r['clusters']}, "
              f"pairs {p['pairs']}")
    return out
