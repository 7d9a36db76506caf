"""Fit covering capsules to a robot's link meshes (the simplified collision model).

``python -m wbc.robot.fit_capsules robots/baxter.yaml`` prints a ``collision:``
section for the robot YAML: one capsule per link that has a visual mesh, in the
link frame (m), covering every mesh vertex.  Child links without joints between
them (fingers on a gripper base) can be merged into their parent with
``--merge child=parent``.  The axis is the vertices' principal direction; the
radius is the largest distance from that axis; the end points are pulled in as
far as the covering condition allows.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pinocchio as pin

from wbc.robot.model import RobotModel, load_robot


def link_vertices(robot: RobotModel, kind: pin.GeometryType = pin.GeometryType.VISUAL
                  ) -> dict[str, np.ndarray]:
    """Mesh vertices of each link in the link frame (m), from the URDF's meshes."""
    geom = pin.buildGeomFromUrdf(robot.model, str(robot.urdf_path), kind,
                                 package_dirs=[str(d) for d in robot.mesh_dirs])
    out: dict[str, list[np.ndarray]] = {}
    for o in geom.geometryObjects:
        g = o.geometry
        if not hasattr(g, "vertices"):
            continue
        V = np.asarray(g.vertices()) * np.asarray(o.meshScale)
        frame = robot.model.frames[o.parentFrame]
        # geometry placement is relative to the parent joint; express in the link frame
        M = frame.placement.inverse() * o.placement
        out.setdefault(frame.name, []).append(V @ M.rotation.T + M.translation)
    return {k: np.vstack(v) for k, v in out.items()}


def capsule_volume(a: np.ndarray, b: np.ndarray, r: float) -> float:
    return float(np.pi * r * r * np.linalg.norm(b - a) + 4.0 / 3.0 * np.pi * r**3)


def fit_capsule(V: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Smallest capsule covering all points ``V``, over candidate axes (the three
    principal directions and the link frame's axes)."""
    c = V.mean(axis=0)
    _, _, Wt = np.linalg.svd(V - c, full_matrices=False)
    best = None
    for axis in [*Wt, *np.eye(3)]:
        cap = _fit_along(V, axis / np.linalg.norm(axis))
        vol = capsule_volume(*cap)
        if best is None or vol < best[0]:
            best = (vol, cap)
    return best[1]


def fit_capsules(V: np.ndarray, max_capsules: int = 2, gain: float = 0.7
                 ) -> list[tuple[np.ndarray, np.ndarray, float]]:
    """One capsule, or ``k <= max_capsules`` capsules over a k-means split of the
    vertices when that cuts the total volume below ``gain`` times the single one."""
    from sklearn.cluster import KMeans

    best = [fit_capsule(V)]
    best_vol = capsule_volume(*best[0])
    for k in range(2, max_capsules + 1):
        labels = KMeans(n_clusters=k, n_init=4, random_state=0).fit_predict(V)
        caps = [fit_capsule(V[labels == i]) for i in range(k) if np.sum(labels == i) >= 4]
        vol = sum(capsule_volume(*c) for c in caps)
        if len(caps) == k and vol < gain * best_vol:
            best, best_vol = caps, vol
    return best


def _fit_along(V: np.ndarray, axis: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    c = V.mean(axis=0)
    s = (V - c) @ axis
    perp = (V - c) - np.outer(s, axis)
    rho = np.linalg.norm(perp, axis=1)
    # centre the axis in the perpendicular plane too (bounding-circle centre approx.)
    off = 0.5 * (perp.max(axis=0) + perp.min(axis=0))
    off -= axis * (off @ axis)
    c = c + off
    s = (V - c) @ axis
    rho = np.linalg.norm((V - c) - np.outer(s, axis), axis=1)
    r = float(rho.max()) * 1.0 + 1e-4
    reach = np.sqrt(np.maximum(r * r - rho * rho, 0.0))
    s0 = float(np.min(s + reach))
    s1 = float(np.max(s - reach))
    if s0 > s1:
        s0 = s1 = 0.5 * (s0 + s1)
    return c + s0 * axis, c + s1 * axis, r


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("robot", type=Path)
    ap.add_argument("--links", nargs="*", default=None, help="links to fit (default: all)")
    ap.add_argument("--merge", nargs="*", default=[],
                    help="child=parent: fit child's mesh into parent")
    ap.add_argument("--max-capsules", type=int, default=2, help="capsules per link at most")
    args = ap.parse_args(argv)
    robot = load_robot(args.robot)
    verts = link_vertices(robot)
    data = robot.model.createData()
    pin.forwardKinematics(robot.model, data, robot.neutral())
    pin.updateFramePlacements(robot.model, data)
    for m in args.merge:
        child, parent = m.split("=")
        Mc = data.oMf[robot.model.getFrameId(child)]
        Mp = data.oMf[robot.model.getFrameId(parent)]
        rel = Mp.inverse() * Mc
        V = verts.pop(child) @ rel.rotation.T + rel.translation
        verts[parent] = np.vstack([verts.get(parent, np.zeros((0, 3))), V])
    print("collision:")
    for link, V in verts.items():
        if args.links and link not in args.links:
            continue
        print(f"  {link}:")
        for a, b, r in fit_capsules(V, args.max_capsules):
            f = lambda x: "[" + ", ".join(f"{v:.4f}" for v in x) + "]"  # noqa: E731
            print(f"    - {{a: {f(a)}, b: {f(b)}, radius: {r:.4f}}}")


if __name__ == "__main__":
    main()
