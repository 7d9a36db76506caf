"""The drawing: colour codes, marker transforms, what a snapshot shows."""

from __future__ import annotations

import numpy as np

from wbc.viz.scene import FORCE_SCALE, ROOT, SHOW_PAIR_WITHIN, Scene
from wbc.viz.shapes import (
    AMBER,
    GREEN,
    GREY,
    RED,
    YELLOW,
    along,
    beta_color,
    capsule_mesh,
    distance_color,
    force_error_color,
    pose,
)
from wbc.viz.snapshot import BodySpec, Pair, RunInfo, Snapshot


def test_colour_codes_follow_the_paper_bands():
    assert force_error_color(2.9) == GREEN and force_error_color(-2.9) == GREEN
    assert force_error_color(4.0) == AMBER and force_error_color(-5.0) == AMBER
    assert force_error_color(5.1) == RED
    assert force_error_color(float("nan")) == GREY
    base = (0.5, 0.1, 0.1, 1.0)
    assert np.allclose(beta_color(1.0, base), base[:3])
    assert np.allclose(beta_color(0.0, base), YELLOW)
    assert np.allclose(beta_color(-3.0, base), YELLOW)            # clipped
    assert distance_color(0.05, 0.1, 0.3) == RED
    assert distance_color(0.2, 0.1, 0.3) != RED
    assert distance_color(0.5, 0.1, 0.3) == GREY


def test_a_unit_marker_is_placed_between_two_points():
    p0, p1 = np.array([0.1, -0.2, 0.3]), np.array([0.4, 0.2, -0.1])
    T = along(p0, p1, width=0.01)
    assert np.allclose(T[:3, :3] @ [0, 0, 0] + T[:3, 3], p0)
    assert np.allclose(T[:3, :3] @ [0, 0, 1] + T[:3, 3], p1)
    assert np.isclose(np.linalg.norm(T[:3, 0]), 0.01)
    V, F = capsule_mesh(0.05, 0.1)
    assert np.isclose(V[:, 2].max(), 0.15) and np.isclose(V[:, 2].min(), -0.15)
    assert np.allclose(np.hypot(V[:, 0], V[:, 1]).max(), 0.05)
    assert F.max() < len(V)


def _snap(drawing, **kw) -> Snapshot:
    return Snapshot(t=1.0, q=drawing.q0, **kw)


def test_a_snapshot_shows_only_what_it_knows(drawing):
    scene = Scene(drawing)
    box = BodySpec("box", "box", (0.1, 0.15, 0.1), (0.8, 0.6, 0.4, 0.5))
    scene.begin_run(RunInfo("one", bodies=[box], path=np.zeros((5, 3)) + [0.5, 0, 0]))
    fr = scene.frame(_snap(drawing))
    assert not fr.visible[f"{ROOT}/force/shaft"] and not fr.visible[f"{ROOT}/target"]
    assert not fr.visible[f"{ROOT}/closest/seg"]
    assert f"{ROOT}/robot/right_upper_elbow" in fr.transforms
    # the box of this run is shown where the snapshot puts it
    box_path = f"{ROOT}/bodies/{box.key()}"
    fr = scene.frame(_snap(drawing, bodies={"box": pose(p=[0.8, -0.4, 0.0])}))
    assert fr.visible[box_path] and np.allclose(fr.transforms[box_path][:3, 3], [0.8, -0.4, 0])
    # the force arrow: along the pad's z axis, FORCE_SCALE m/N, coloured by the error
    pad = pose(np.eye(3), [0.7, -0.4, 0.0])
    fr = scene.frame(_snap(drawing, pad=pad, f_meas=10.0, f_d=10.5, x_d=np.zeros(3),
                           offset=np.array([0.0, 0.0, 0.002])))
    assert fr.visible[f"{ROOT}/force/shaft"] and fr.visible[f"{ROOT}/force/head"]
    assert fr.colors[f"{ROOT}/force/shaft"][:3] == GREEN
    head = fr.transforms[f"{ROOT}/force/head"][:3, 3]           # the pad's z is world z
    assert np.allclose(head[:2], [0.7, -0.4]) and 0.0 < head[2] < 10 * FORCE_SCALE
    assert np.allclose(fr.transforms[f"{ROOT}/force/expected"][:3, 3],
                       [0.7, -0.4, 10.5 * FORCE_SCALE])
    assert fr.visible[f"{ROOT}/offset"] and fr.visible[f"{ROOT}/target"]
    assert np.allclose(fr.transforms[f"{ROOT}/target"][:3, 3], [0, 0, 0.002])
    fr = scene.frame(_snap(drawing, pad=pad, f_meas=20.0, f_d=10.0))
    assert fr.colors[f"{ROOT}/force/shaft"][:3] == RED
    # β colours the elbow
    fr = scene.frame(_snap(drawing, beta=0.0))
    elbow = [p for p in fr.colors if "/robot/" in p]
    assert elbow and all(np.allclose(fr.colors[p][:3], YELLOW) for p in elbow)
    # the closest pair: shown when near, hidden beyond SHOW_PAIR_WITHIN
    near = Pair(np.array([0.3, -0.7, 0.3]), np.array([0.3, -0.78, 0.3]), 0.08)
    fr = scene.frame(_snap(drawing, pairs=[near]))
    assert fr.visible[f"{ROOT}/closest/seg"] and fr.colors[f"{ROOT}/closest/seg"][:3] == RED
    far = Pair(near.p_robot, near.p_obstacle + [0, -2.0, 0], SHOW_PAIR_WITHIN + 0.5)
    assert not scene.frame(_snap(drawing, pairs=[far])).visible[f"{ROOT}/closest/seg"]


def test_bodies_of_another_run_are_hidden(drawing):
    scene = Scene(drawing)
    a = BodySpec("obstacle", "sphere", (0.05,), (1, 0, 0, 1))
    b = BodySpec("obstacle", "sphere", (0.08,), (1, 0, 0, 1))       # same name, new shape
    scene.begin_run(RunInfo("first", bodies=[a]))
    new = scene.begin_run(RunInfo("second", bodies=[b]))
    assert list(new) == [f"{ROOT}/bodies/{b.key()}"]
    fr = scene.frame(_snap(drawing, bodies={"obstacle": np.eye(4)}))
    assert fr.visible[f"{ROOT}/bodies/{b.key()}"] and not fr.visible[f"{ROOT}/bodies/{a.key()}"]
    assert all(not v for p, v in scene.idle_frame().visible.items())


def test_the_robot_is_drawn_from_its_urdf_meshes(drawing):
    assert len(drawing.visuals) > 20
    assert {"right_upper_elbow", "right_lower_elbow"} <= set(drawing.highlight)
    assert "right_lower_elbow" in drawing.moving and "torso" not in drawing.moving
    poses = drawing.link_poses(drawing.q0)
    model = drawing.robot
    model.update(drawing.q0)
    ee = model.ee_pose().translation
    assert np.allclose(poses[model.config.ee_frame][:3, 3], ee, atol=1e-9)
