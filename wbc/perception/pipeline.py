"""The perception pipeline: depth frame + joint state -> obstacle clusters and closest pairs.

NOTES.md section 4 (obstacle detection, A.3 and ref. [5]), stage by stage
(``docs/perception.md`` has the whole story):

1. :mod:`~wbc.perception.cloud` -- depth image to world points, invalid pixels
   dropped, only the pixels that can see the region of interest (the collision
   capsules' box grown by ``roi.max_distance``, within ``roi.workspace``);
2. :mod:`~wbc.perception.voxel` -- voxel grid, bounded number of points;
3. :mod:`~wbc.perception.self_filter` -- the robot's own points removed;
4. :mod:`~wbc.perception.exclusion` -- the carried box, the pad and the
   partner's hands (EE-attached regions) and known fixtures removed;
5. :mod:`~wbc.perception.segment` -- obstacle clusters, outliers rejected;
   :mod:`~wbc.perception.shape` -- each cluster's hidden side: a capsule (or a
   sphere) fitted behind its visible points, seen from the camera;
6. :mod:`~wbc.perception.distance` -- closest pairs ``(p_r, p_obj)`` and ``L``
   per link, for the repulsion task and β.

:meth:`Perception.update` runs them on one frame, with the joint configuration
the frame was exposed at, and times each stage.  Between frames,
:meth:`Perception.pairs_at` re-measures the last obstacle points against the
robot at its *current* configuration (the obstacles are in the world frame; the
robot moves between frames): that is cheap and runs every control tick.  The
temporal policy (stale frames, dropouts) is :mod:`wbc.perception.tracker`, the
obstacles' motion between frames :mod:`wbc.perception.motion`.

Units SI; points in the world frame (the robot's URDF root).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from wbc.interface import DepthFrame
from wbc.perception.cloud import DepthProjector
from wbc.perception.config import PerceptionConfig, load_perception_config
from wbc.perception.distance import closest_pairs, min_distance
from wbc.perception.exclusion import ExclusionRegions
from wbc.perception.segment import Cluster, Segmenter
from wbc.perception.self_filter import SelfFilter
from wbc.perception.shape import Shape, cluster_pixels, fit_shape
from wbc.perception.voxel import VoxelGrid
from wbc.robot.capsules import ClosestPair
from wbc.robot.model import RobotModel

STAGES = ("cloud", "voxel", "self_filter", "exclusion", "segment", "shape", "distance")


@dataclass(frozen=True)
class PerceptionResult:
    """What one frame gave.

    ``t``/``seq``: the frame's exposure time (s) and number; ``q``: the joint
    configuration (rad) the self filter and the pairs used; ``pairs``: closest
    pairs (nearest first, ``L < distance.max_distance``); ``clusters``: obstacle
    clusters; ``points`` (N, 3) (m, world) and ``labels`` (N,): the obstacle
    voxels and their cluster; ``voxel_size`` (m, effective); ``timings``: ms per
    stage and ``total``; ``counts``: points/voxels after each stage; ``shapes``:
    the solid fitted behind each cluster (its hidden side), ``camera``: the
    camera's position (m, world).
    """

    t: float
    seq: int
    q: np.ndarray
    pairs: list[ClosestPair]
    clusters: list[Cluster]
    points: np.ndarray
    labels: np.ndarray
    voxel_size: float
    timings: dict[str, float] = field(default_factory=dict)
    counts: dict[str, int] = field(default_factory=dict)
    shapes: list[Shape] = field(default_factory=list)
    camera: np.ndarray | None = None

    @property
    def min_distance(self) -> float:
        """Smallest ``L`` (m) of the pairs, +inf when no obstacle is near."""
        return min_distance(self.pairs)


class Perception:
    """The pipeline (module docstring).

    ``robot``: the controller's robot model (read only: the pipeline places
    capsules in its own pinocchio ``Data``); ``config``: a
    :class:`PerceptionConfig`, a YAML path, a mapping, or None for the defaults.
    Frame names in the config are checked against ``robot`` here
    (:class:`wbc.errors.ConfigError` naming file, field and value).
    """

    def __init__(self, robot: RobotModel,
                 config: PerceptionConfig | str | Path | dict | None = None) -> None:
        cfg = config if isinstance(config, PerceptionConfig) else load_perception_config(config)
        cfg.check()
        self.config = cfg
        self.robot = robot
        src = cfg.source
        self.projector = DepthProjector(cfg.cloud.stride, cfg.cloud.z_min, cfg.cloud.z_max)
        self.grid = VoxelGrid(cfg.voxel.size, cfg.voxel.max_points, cfg.voxel.min_points)
        self.self_filter = SelfFilter(robot, cfg.self_filter.body, cfg.self_filter.margin,
                                      cfg.self_filter.use_collision_model, source=src)
        self.exclusion = ExclusionRegions(robot, cfg.exclusion.regions, cfg.exclusion.margin,
                                          source=src)
        self.static = ExclusionRegions(robot, cfg.static, cfg.exclusion.margin, field="static",
                                       source=src)   # world-frame regions (the schema checks)
        s = cfg.segment
        self.segmenter = Segmenter(s.method, s.connectivity, s.min_voxels, s.min_points, s.gap)
        self._data_now = robot.model.createData()
        self.last: PerceptionResult | None = None

    # ------------------------------------------------------------------ per frame
    def roi(self) -> tuple[np.ndarray, np.ndarray]:
        """World box (m) of the region of interest at the last self-filter update."""
        lo, hi = self.self_filter.arm_aabb(self.config.roi.max_distance)
        r = self.config.roi
        if r.workspace_min is not None:
            lo = np.maximum(lo, r.workspace_min)
            hi = np.minimum(hi, r.workspace_max)
        return lo, hi

    def update(self, frame: DepthFrame, q: np.ndarray) -> PerceptionResult:
        """Run the pipeline on ``frame`` with the robot at ``q`` (rad), the joint
        configuration at the frame's exposure time ``frame.t``."""
        cfg = self.config
        tm: dict[str, float] = {}
        cn: dict[str, int] = {}
        pc = time.perf_counter
        t0 = pc()
        sf = self.self_filter
        sf.update(q)
        lo, hi = self.roi()
        roi_ok = bool(np.all(hi > lo))
        if roi_ok:
            cloud = self.projector.project(frame, lo, hi)
            xyz = cloud.xyz
            cn["pixels"] = cloud.n_pixels
            cn["valid"] = cloud.n_valid
        else:
            xyz = np.zeros((3, 0), np.float32)
            cn["pixels"] = cn["valid"] = 0
        cn["cloud"] = xyz.shape[1]
        t1 = pc()
        tm["cloud"] = t1 - t0
        vox = self.grid.downsample_xyz(xyz)
        cn["voxel"] = len(vox)
        t2 = pc()
        tm["voxel"] = t2 - t1
        res = sf.apply(vox.points, cfg.voxel.size)
        keep = ~res.robot
        cn["self_filter"] = int(keep.sum())
        t3 = pc()
        tm["self_filter"] = t3 - t2
        idx = np.flatnonzero(keep)
        pts = vox.points[idx]
        if len(self.exclusion) and len(idx):
            m = self.exclusion.mask(pts, sf.data)
            idx, pts = idx[~m], pts[~m]
        if len(self.static) and len(idx):
            m = self.static.mask(pts, None)
            idx, pts = idx[~m], pts[~m]
        cn["exclusion"] = len(idx)
        t4 = pc()
        tm["exclusion"] = t4 - t3
        sub = vox.subset(idx)
        labels = self.segmenter.labels(sub)
        ok = labels >= 0
        clusters = self.segmenter.clusters(sub.subset(ok), labels[ok])
        cn["segment"] = int(ok.sum())
        cn["clusters"] = len(clusters)
        t5 = pc()
        tm["segment"] = t5 - t4
        cam = np.asarray(frame.pose, float)[:3, 3].copy()
        shapes: list[Shape] = []
        sh = cfg.shape
        if sh.method == "capsule" and clusters:
            sub_ok = sub.subset(ok)
            pix = cluster_pixels(xyz, sub_ok.ijk, labels[ok], vox.size, len(clusters),
                                 cfg.voxel.min_points if vox.level == 0 else 1)
            shapes = [fit_shape(pix[c.id], cam, c.id, elongation=sh.elongation,
                                radius_max=sh.radius_max, min_points=sh.min_points,
                                pad=sh.pad) for c in clusters]
        cn["shapes"] = sum(s.kind != "none" for s in shapes)
        t6 = pc()
        tm["shape"] = t6 - t5
        j = idx[ok]
        obst = vox.points[j]
        pairs = closest_pairs(sf.arm.links, sf.arm.frame_ids, sf.A, sf.B, sf.arm.radius, obst,
                              labels[ok], cfg.distance.per, cfg.distance.max_distance,
                              res.d_arm[:, j], res.t_arm[:, j], shapes)
        cn["pairs"] = len(pairs)
        t7 = pc()
        tm["distance"] = t7 - t6
        tm["total"] = t7 - t0
        timings = {k: 1e3 * v for k, v in tm.items()}
        out = PerceptionResult(float(frame.t), int(frame.seq), np.array(q, float), pairs,
                               clusters, obst, labels[ok], vox.size, timings, cn, shapes, cam)
        self.last = out
        return out

    # ------------------------------------------------------------------- per tick
    def pairs_at(self, q: np.ndarray, result: PerceptionResult | None = None
                 ) -> list[ClosestPair]:
        """Closest pairs of ``result``'s obstacle points (default: the last frame's)
        and the robot at ``q`` (rad), e.g. the current joint state between frames."""
        r = self.last if result is None else result
        if r is None or (len(r.points) == 0 and not r.shapes):
            return []
        sf = self.self_filter
        pin.framesForwardKinematics(self.robot.model, self._data_now, np.asarray(q, float))
        A, B = sf.arm.world_segments(self._data_now)
        return closest_pairs(sf.arm.links, sf.arm.frame_ids, A, B, sf.arm.radius, r.points,
                             r.labels, self.config.distance.per,
                             self.config.distance.max_distance, shapes=r.shapes)


def load_perception(path: str | Path, robot: RobotModel) -> Perception:
    """A :class:`Perception` from a perception config YAML."""
    return Perception(robot, load_perception_config(path))
