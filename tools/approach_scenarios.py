"""Write the family of obstacle approaches (issue 20): ``scenarios/approaches/``.

A person's forearm (the default scenario's capsule: radius 4.5 cm, 35 cm long)
comes at Baxter's elbow from the side (the default's direction, the robot's
right), from above, from below, in front and behind, and two forearms at once
(side and above).  Each approach is aimed at where the elbow *will be* when the
forearm arrives: the elbow of an obstacle-free carry (partner 1, force
control, the default scenario) at the arrival time ``T_ARRIVE``.  The forearm
stops where its surface would be ``GAP`` m from the arm's capsules if the arm
did not avoid, holds ``HOLD`` s, and leaves the way it came.

An approach must not strike the carried box: a forearm that hits the box shakes
the squeeze whatever the arm does, which tests something other than the
avoidance (the world reports it as ``obstacle_box`` events).  Every path is
checked against the box of the same obstacle-free carry, at every sweep speed:
its surface must stay ``BOX_CLEARANCE`` m from the box's.  A horizontal
approach that does not is tilted upwards, in ``TILT_STEP`` steps, until it
does; a path that cannot be made to is an error.  Straight in front at the
elbow's height, the forearm starts beside the box's far corner, where the
partner's hands are, and at 0.3 m/s it struck the box at 1.15 s while the box
stood on its stand (session 12), so "front" comes from in front and above.

Each path is plain waypoints (minimum jerk between them, docs/world.md): at
rest at ``START`` m from its closest point until ``t_go``, then at the
closest point at ``T_ARRIVE``.  A minimum-jerk move of ``D`` m in ``T`` s peaks
at ``1.875 D / T`` m/s, so the approach's peak speed ``v`` sets
``t_go = T_ARRIVE - 1.875 START / v``.  The files are written at
``SPEED`` m/s; ``sweeps/approaches/<name>.yaml`` sweep ``SPEEDS`` through
``obstacles[0].path[1].t`` (``t_go``; both obstacles of ``two``) over partners
1-16.  All values SI (m, s, rad).

    .venv/bin/python tools/approach_scenarios.py      # rewrites both folders
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

#: when the forearm is closest (s): mid-carry (cue at 1 s, 6 s carry), as the default's
T_ARRIVE = 4.0
#: how long it stays there (s)
HOLD = 1.0
#: how long it takes to leave (s)
LEAVE = 1.5
#: its start and end: this far (m) from its closest point, along the approach
START = 0.6
#: its surface's distance (m) to the arm's capsules if the arm did not avoid
GAP = 0.03
#: the peak speed the files are written at (m/s), and the speeds the sweeps run
SPEED = 0.6
SPEEDS = (0.3, 0.5, 0.7, 1.0)
#: the forearm's surface stays this far (m) from the box's at every speed: the
#: partner's palms on the box's far face are 2 cm thick, and a margin
BOX_CLEARANCE = 0.05
#: a horizontal approach that strikes the box is tilted up in these steps (rad), at most MAX_TILT
TILT_STEP, MAX_TILT = np.radians(5.0), np.radians(60.0)
#: the elbow's link (its capsule is the sphere around joint e1)
ELBOW = "right_lower_elbow"
RADIUS, HALF = 0.045, 0.13
#: approach directions (world unit vectors from the elbow to the forearm's
#: start) and the forearm's axis (rpy: a capsule's axis is its local z)
APPROACHES = {
    "side": ((0.0, -1.0, 0.0), (0.0, 1.5708, 0.0), "from the robot's right (the default's way)"),
    "above": ((0.0, 0.0, 1.0), (0.0, 1.5708, 0.0), "down onto the elbow from above"),
    "below": ((0.0, 0.0, -1.0), (0.0, 1.5708, 0.0), "up under the elbow from below"),
    "front": ((1.0, 0.0, 0.0), (0.0, 0.0, 0.0), "at the elbow from in front, held upright"),
    "behind": ((-1.0, 0.0, 0.0), (0.0, 0.0, 0.0), "at the elbow from behind, held upright"),
}


def t_go(speed: float, start: float = START, t_arrive: float = T_ARRIVE) -> float:
    """When the forearm leaves its start (s) to peak at ``speed`` m/s."""
    return round(t_arrive - 1.875 * start / speed, 3)


class BoxTrack:
    """Where the box of an obstacle-free carry is: its centre at the world's
    recorded times (m, world), its orientation (the carry holds the pad's, so
    the box's yaw stays its start's; the tilt is under a degree) and half sizes (m)."""

    def __init__(self, t: np.ndarray, centre: np.ndarray, R: np.ndarray, half: np.ndarray) -> None:
        self.t, self.centre, self.R, self.half = t, centre, R, half

    def gap(self, points: np.ndarray, k: int) -> float:
        """The smallest distance (m) of ``points`` (n, 3) to the box at sample ``k``."""
        local = (points - self.centre[k]) @ self.R          # in the box frame
        out = np.maximum(np.abs(local) - self.half, 0.0)
        return float(np.min(np.linalg.norm(out, axis=1)))


def obstacle_free_carry():
    """The obstacle-free carry (partner 1, force control, the default scenario):
    its run and its box's track."""
    from wbc.transport.experiments import _scenario, carry, learn_from_teaching
    from wbc.world.world import World

    sc = _scenario(None)
    stage, _ = learn_from_teaching(sc)
    run = carry(sc, stage, seed=1, force_control=True, obstacles=False)
    w = World(sc)
    try:
        R = w.truth.box_pose()[1]
    finally:
        w.close()
    h = run.history
    return run, BoxTrack(np.asarray(h["t"], float), np.asarray(h["box_pos"], float), R,
                         0.5 * np.asarray(sc.box.size, float))


def elbow_at_arrival(run) -> tuple[np.ndarray, np.ndarray]:
    """The carry's joints at ``T_ARRIVE`` and the elbow's position (m, world)."""
    from wbc.stack import load_stack

    k = int(np.argmin(np.abs(run.log["t"] - T_ARRIVE)))
    q = run.log["q"][k]
    model = load_stack(ROOT / "tasks" / "carry.yaml").robot
    model.update(q)
    return q, model.frame_pose(model.frame_id(ELBOW)).translation.copy()


def box_clearance(path_: list[dict], box: BoxTrack) -> float:
    """How near (m) the forearm on ``path_`` comes to the box: its surface to
    the box's, over the box's track (every 20 ms, points 1 cm apart on its axis;
    the axis is the first waypoint's, as on every approach path)."""
    from wbc.world.mjcf import rpy_to_matrix
    from wbc.world.obstacles import ObstaclePath
    from wbc.world.scenario import ObstacleConfig

    p = ObstaclePath(ObstacleConfig(name="forearm", shape="capsule", size=[RADIUS, HALF],
                                    path=path_))
    along = np.linspace(-HALF, HALF, 27)[:, None] * (
        rpy_to_matrix(np.asarray(path_[0]["rpy"])) @ np.array([0.0, 0.0, 1.0]))
    return min(box.gap(p.at(float(t))[0] + along, k) for k, t in enumerate(box.t)) - RADIUS


def tilted(d: np.ndarray, angle: float) -> np.ndarray:
    """A horizontal approach direction ``d`` turned ``angle`` rad upwards."""
    return np.cos(angle) * d + np.sin(angle) * np.array([0.0, 0.0, 1.0])


def clear_direction(model, elbow: np.ndarray, d: np.ndarray, rpy, box: BoxTrack
                    ) -> tuple[np.ndarray, float, np.ndarray]:
    """The approach direction (the first of ``d`` tilted up by 0, ``TILT_STEP``,
    ... rad) whose path clears the box by ``BOX_CLEARANCE`` at every speed of
    ``SPEEDS``: ``(direction, tilt rad, closest centre)``."""
    horizontal = abs(d[2]) < 1e-9
    angle, worst = 0.0, -np.inf
    while angle <= MAX_TILT + 1e-9:
        u = tilted(d, angle) if horizontal else d
        c = closest_point(model, elbow, u, rpy)
        worst = min(box_clearance(path(c, u, rpy, v), box) for v in SPEEDS)
        if worst >= BOX_CLEARANCE:
            return u, angle, c
        if not horizontal:
            break
        angle += TILT_STEP
    raise SystemExit(f"approach {d.tolist()}: the forearm comes within {worst:.3f} m of the box "
                     f"(needs {BOX_CLEARANCE} m) at some speed of {SPEEDS}")


def surface_gap(model, centre: np.ndarray, rpy: tuple[float, float, float]) -> float:
    """The forearm's (capsule at ``centre``, axis from ``rpy``) distance to the
    arm's capsules (m) at the model's last update."""
    from wbc.robot.capsules import segment_segment_closest
    from wbc.world.mjcf import rpy_to_matrix

    axis = rpy_to_matrix(np.asarray(rpy)) @ np.array([0.0, 0.0, 1.0])
    A, B = model.capsules.world_segments()
    P0 = np.tile(centre - HALF * axis, (len(A), 1))
    P1 = np.tile(centre + HALF * axis, (len(A), 1))
    p, q = segment_segment_closest(P0, P1, A, B)
    return float(np.min(np.linalg.norm(p - q, axis=1) - model.capsules.radius - RADIUS))


def closest_point(model, elbow: np.ndarray, d: np.ndarray, rpy) -> np.ndarray:
    """The forearm's centre on the ray ``elbow + s d`` at ``GAP`` m from the arm (bisection)."""
    lo, hi = 0.0, 1.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if surface_gap(model, elbow + mid * d, rpy) < GAP:
            lo = mid
        else:
            hi = mid
    return elbow + hi * d


def path(closest: np.ndarray, d: np.ndarray, rpy, speed: float) -> list[dict]:
    far = closest + START * d
    pose = lambda t, p: {"t": float(t), "pos": [round(float(x), 4) for x in p],  # noqa: E731
                         "rpy": list(rpy)}
    return [pose(0.0, far), pose(t_go(speed), far), pose(T_ARRIVE, closest),
            pose(T_ARRIVE + HOLD, closest), pose(T_ARRIVE + HOLD + LEAVE, far)]


def main() -> None:
    from wbc.stack import load_stack

    base = yaml.safe_load((ROOT / "scenarios" / "default.yaml").read_text())
    run, box = obstacle_free_carry()
    q, elbow = elbow_at_arrival(run)
    model = load_stack(ROOT / "tasks" / "carry.yaml").robot
    model.update(q)
    closest, direction, how = {}, {}, {}
    for name, (d, rpy, what) in APPROACHES.items():
        direction[name], tilt, closest[name] = clear_direction(model, elbow, np.asarray(d, float),
                                                               rpy, box)
        how[name] = what if tilt == 0.0 else \
            f"{what}, {np.degrees(tilt):.0f} deg above the horizontal (clear of the box)"
    out = ROOT / "scenarios" / "approaches"
    sweeps = ROOT / "sweeps" / "approaches"
    out.mkdir(exist_ok=True)
    sweeps.mkdir(exist_ok=True)
    plans = {name: [(name, name)] for name in APPROACHES}
    plans["two"] = [("side", "forearm_side"), ("above", "forearm_above")]
    for name, members in plans.items():
        sc = dict(base)
        sc["robot"] = dict(base["robot"], description="../../robots/baxter.yaml")
        sc["name"] = f"approach_{name}"
        what = " and ".join(how[m] for m, _ in members)
        sc["description"] = (f"the default carry; a forearm comes {what}, peaking at {SPEED} m/s, "
                             f"closest ({GAP * 100:.0f} cm from an unavoiding arm) at "
                             f"{T_ARRIVE} s for {HOLD} s")
        sc["obstacles"] = [{"name": label if name == "two" else "forearm", "shape": "capsule",
                            "size": [RADIUS, HALF],
                            "path": path(closest[m], direction[m], APPROACHES[m][1], SPEED)}
                           for m, label in members]
        head = (f"# Written by tools/approach_scenarios.py (issue 20; its docstring says how):\n"
                f"# the default carry with a forearm coming {what}.\n"
                f"# Peak speed {SPEED} m/s: it leaves its start ({START} m out) at "
                f"path[1].t = {t_go(SPEED)} s\n# (t_go = {T_ARRIVE} - 1.875 x {START} / v). "
                "All values SI.\n")
        (out / f"{name}.yaml").write_text(head + yaml.safe_dump(sc, sort_keys=False,
                                                               default_flow_style=None))
        variants = {f"obstacles[{i}].path[1].t": [t_go(v) for v in SPEEDS]
                    for i in range(len(members))}
        sw = {"name": f"approach_{name}_speeds",
              "description": f"the obstacle carry, forearm {what}, at {SPEEDS} m/s peak",
              "scenario": f"../../scenarios/approaches/{name}.yaml",
              "experiments": ["obstacle"], "partners": "1-16", "variants": variants,
              "combine": "zip"}
        (sweeps / f"{name}.yaml").write_text(
            f"# Written by tools/approach_scenarios.py: speeds {list(SPEEDS)} m/s through the\n"
            f"# forearm's start time t_go = {T_ARRIVE} - 1.875 x {START} / v (s).\n"
            f"#   wbc sweep sweeps/approaches/{name}.yaml --out out/approach_{name}\n"
            + yaml.safe_dump(sw, sort_keys=False, default_flow_style=None))
        gap = min(box_clearance(path(closest[m], direction[m], APPROACHES[m][1], v), box)
                  for m, _ in members for v in SPEEDS)
        print(f"{name}: closest centre {np.round(closest[members[0][0]], 3).tolist()}, "
              f"{gap * 100:.1f} cm from the box at the nearest")


if __name__ == "__main__":
    main()
