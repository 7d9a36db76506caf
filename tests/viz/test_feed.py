"""Feeding the views from running carries: what a snapshot holds, and the hooks."""

from __future__ import annotations

import numpy as np

from tests.viz.conftest import make_carry
from wbc.viz.feed import Watch, planned_path, world_bodies
from wbc.viz.snapshot import Snapshot


class Sink:
    """Keeps everything (a recorder without the page)."""

    def __init__(self, every: int = 10) -> None:
        self.runs, self.snaps, self.every, self.n = [], [], every, 0

    def begin_run(self, info) -> None:
        self.runs.append(info)

    def wants(self, t: float) -> bool:
        self.n += 1
        return self.n % self.every == 0

    def show(self, snap: Snapshot) -> None:
        self.snaps.append(snap)


def test_a_snapshot_holds_the_log_the_source_and_the_truth():
    world, ctrl = make_carry()
    sink = Sink()
    ticks = []
    watch = Watch([sink], label="obstacle", progress=lambda label, k, n: ticks.append((k, n)))
    watch.attach(ctrl, world, kind="carry")
    ctrl.run(4.5)
    info = sink.runs[0]
    assert info.label == "obstacle, partner 1" and info.kind == "carry"
    names = {b.name for b in info.bodies}
    assert {"box", "partner_palm_left", "partner_palm_right", "obstacle/forearm",
            "ee_pad"} <= names
    assert not any(n.startswith(("visual/", "capsule/")) for n in names)   # robot: URDF
    assert info.path is not None and np.linalg.norm(info.path[-1] - info.path[0]) > 0.2
    assert ticks[-1] == (449, 450)
    s = sink.snaps[-1]
    log = ctrl.log
    assert s.t == log.t[-1] and np.allclose(s.x_d, log.x_d[-1])
    assert np.allclose(s.offset, log.offset[-1]) and s.beta == log.beta[-1]
    assert np.allclose(s.q, world.truth.joint_positions(), atol=0.02)   # the true joints
    box, _ = world.truth.box_pose()
    assert np.allclose(s.bodies["box"][:3, 3], box, atol=0.01)
    pad, _ = world.truth.pad_pose()
    assert np.allclose(s.pad[:3, 3], pad, atol=0.01)
    assert s.pairs and s.pairs[0].distance == min(p.distance for p in s.pairs) < 0.3
    world.close()


def test_attach_makes_the_feed_an_observer_and_wraps_nothing():
    from wbc.transport.loop import CarryController

    orig = CarryController.run
    world, ctrl = make_carry(obstacles=False)
    sink = Sink(every=1)
    feed = Watch([sink]).attach(ctrl, world)
    assert ctrl.observers == [feed]
    assert CarryController.run is orig and "run" not in ctrl.__dict__   # nothing wrapped
    ctrl.run(0.5)
    assert len(sink.runs) == 1 and len(sink.snaps) == 50    # each tick once
    assert [s.t for s in sink.snaps] == ctrl.log.t
    world.close()
    # the convention of experiments.carry(hook=...): called, then ctrl.run(duration)
    world, ctrl = make_carry(obstacles=False)
    sink = Sink(every=1)
    hook = Watch([sink]).attach
    hook(ctrl, world)
    ctrl.run(0.3)
    assert len(sink.snaps) == 30 and sink.snaps[-1].bodies              # its world's
    assert "obstacle/forearm" not in {b.name for b in sink.runs[0].bodies}
    world.close()


def test_world_bodies_and_the_planned_path_of_a_stage():
    world, ctrl = make_carry()
    specs, ids = world_bodies(world)
    assert len(specs) == len(ids)
    box = next(b for b in specs if b.name == "box")
    assert box.kind == "box" and np.allclose(box.size, (0.1, 0.15, 0.1)) and box.rgba[3] < 1
    floor = next(b for b in specs if b.kind == "plane")
    assert floor.size[0] <= 1.5
    path = planned_path(ctrl.stage)
    assert path is not None and len(path) > 100
    ctrl.run(0.2)                          # the path was computed on a copy
    assert np.allclose(ctrl.log.x_d[0], path[0], atol=0.02)
    world.close()


def test_a_perception_source_gives_the_cloud_and_the_obstacle_voxels():
    world, ctrl = make_carry(perception=True)
    sink = Sink(every=25)
    Watch([sink]).attach(ctrl, world)
    ctrl.run(4.5)
    s = sink.snaps[-1]
    assert s.cloud is not None and s.cloud.shape[1] == 3 and len(s.cloud) > 1000
    assert s.cloud_seq >= 0
    assert s.voxels is not None and len(s.voxels) > 0          # the forearm, seen
    world.close()


def test_realtime_paces_the_simulation_to_the_wall_clock():
    import time

    world, ctrl = make_carry(obstacles=False)
    t0 = time.perf_counter()
    Watch([], realtime=True).attach(ctrl, world)
    ctrl.run(1.0)
    assert time.perf_counter() - t0 >= 0.95
    world.close()
