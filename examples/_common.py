"""What the examples share: the repository's paths, the command line, the printed
outcome, a meshcat view.

Not an example (the test runs ``examples/[!_]*.py``).  :func:`check` prints
one measured outcome as ``outcome: <what> = <value> <unit> <op> <bound>`` and
exits with status 1 when it does not hold; ``tests/test_examples.py`` runs
every example and checks each such line again.  ``--view`` opens
pinocchio's :class:`~pinocchio.visualize.MeshcatVisualizer` on the robot's
full URDF (its meshes): the controlled joints at the example's ``q``, every
other joint at the description's locked pose; obstacles and targets are drawn
as spheres.  Headless runs never import meshcat.
"""

from __future__ import annotations

import argparse
import atexit
import operator
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
TASKS = ROOT / "tasks"
ROBOTS = ROOT / "robots"


def parser(doc: str | None, steps: int | None,
           **more: tuple[type, object, str]) -> argparse.ArgumentParser:
    """``--steps N`` (control ticks; none if ``steps`` is None), ``--view`` (meshcat),
    and ``more`` options
    ``name=(type, default, help)``; the description is the example's docstring."""
    p = argparse.ArgumentParser(description=(doc or "").split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    if steps is not None:
        p.add_argument("--steps", type=int, default=steps, help=f"control ticks (default {steps})")
    p.add_argument("--view", action="store_true", help="show the run in meshcat")
    for name, (typ, default, text) in more.items():
        p.add_argument(f"--{name.replace('_', '-')}", type=typ, default=default, help=text)
    return p


def sphere_points(center, radius: float, n: int = 120, seed: int = 0) -> np.ndarray:
    """``n`` points on a sphere's surface (world, m): what a depth camera sees of a
    ball, as the obstacle points of the repulsion (A19) and of β (A29)."""
    u = np.random.default_rng(seed).normal(size=(n, 3))
    return np.asarray(center, float) + radius * u / np.linalg.norm(u, axis=1, keepdims=True)


def jacobian_gap(task, robot, q: np.ndarray, eps: float = 1e-7) -> float:
    """Largest gap between ``task``'s Jacobian at ``q`` and finite differences of
    its error, ``-(e(q ⊕ eps e_k) - e(q)) / eps`` (the sign convention: ``e`` is
    target - current, ``d(current)/dt = J q'``)."""
    robot.update(q)
    J, e0 = task.compute_jacobian(robot), task.compute_error(robot)
    fd = []
    for k in range(robot.nv):
        robot.update(robot.integrate(q, eps * np.eye(robot.nv)[k]))
        fd.append(-(task.compute_error(robot) - e0) / eps)
    robot.update(q)
    return float(np.abs(np.array(fd).T - J).max())


_OPS = {"<": operator.lt, "<=": operator.le, ">": operator.gt, ">=": operator.ge}


def teacher_carry(world, sc):
    """The carry's stack (``tasks/carry.yaml``) at the world's start and the
    teacher's stage from the EE there (a minimum-jerk displacement and a
    squeeze above the slip threshold ``m g / (2 mu)``): ``(stack, stage, start)``."""
    from wbc.stack import load_stack
    from wbc.transport.teach import TeacherStage

    stack = load_stack(TASKS / "carry.yaml")
    stage = TeacherStage.from_scenario(sc, stack.robot, world.robot.joint_state().q)
    return stack, stage, stage.start.copy()


def check(what: str, value: float, op: str, bound: float, unit: str = "") -> None:
    """Print a measured outcome; exit with status 1 unless ``value op bound``."""
    line = f"outcome: {what} = {value:.6g} {unit} {op} {bound:g}".replace("  ", " ")
    print(line, flush=True)
    if not _OPS[op](float(value), bound):
        print(f"FAILED: {what} = {value:.6g} {unit}, expected {op} {bound:g}", file=sys.stderr)
        raise SystemExit(1)


class Viewer:
    """The robot of a :class:`wbc.RobotModel` in meshcat, or nothing (``enabled`` False).

    On a terminal it waits for Enter before the run (open the printed page)
    and after it.  ``show(q, dt)`` draws the configuration ``q`` (the model's
    ``nq`` values) and waits ``dt`` s (real time); ``sphere(name, center, radius)`` draws or
    moves a sphere (world, m).
    """

    def __init__(self, robot, enabled: bool = True) -> None:
        self.enabled = enabled
        if not enabled:
            return
        import meshcat.geometry as mg
        import pinocchio as pin
        from pinocchio.visualize import MeshcatVisualizer

        self._mg = mg
        root = pin.JointModelFreeFlyer() if robot.floating_joint else None
        dirs = [str(d) for d in robot.mesh_dirs]
        args = (str(robot.urdf_path), dirs) + ((root,) if root is not None else ())
        model, collision, visual = pin.buildModelsFromUrdf(*args)
        self.q_full = robot.q_full_locked.copy()
        self._slots = []                       # (full idx_q, reduced idx_q, nq)
        for name in robot.joint_names:
            j = robot.model.joints[robot.model.getJointId(name)]
            jf = model.joints[model.getJointId(name)]
            self._slots.append((jf.idx_q, j.idx_q, j.nq))
        self.viz = MeshcatVisualizer(model, collision, visual)
        self.viz.initViewer(open=False)
        self.viz.loadViewerModel()
        print(f"meshcat: {self.viz.viewer.url()}")
        self._spheres: set[str] = set()
        if sys.stdin.isatty():       # time to open the page; the server ends with the script
            input("open the page, then press Enter to start ")
            atexit.register(input, "press Enter to end (and close the view) ")

    def show(self, q: np.ndarray, dt: float = 0.0) -> None:
        if not self.enabled:
            return
        for full, red, n in self._slots:
            self.q_full[full:full + n] = q[red:red + n]
        self.viz.display(self.q_full)
        if dt > 0:
            time.sleep(dt)

    def sphere(self, name: str, center, radius: float, color: int = 0xE07040) -> None:
        if not self.enabled:
            return
        node = self.viz.viewer["wbc"][name]
        if name not in self._spheres:
            node.set_object(self._mg.Sphere(radius), self._mg.MeshLambertMaterial(color=color,
                                                                                 opacity=0.8))
            self._spheres.add(name)
        T = np.eye(4)
        T[:3, 3] = center
        node.set_transform(T)
