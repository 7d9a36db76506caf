"""The family of obstacle approaches (scenarios/approaches/, issue 20) and the
joint position margin that keeps the *measured* joints inside their limits."""

from __future__ import annotations

import sys

import numpy as np
import pytest
import yaml

from tests.conftest import ROOT

sys.path.insert(0, str(ROOT / "tools"))
import approach_scenarios as A  # noqa: E402

NAMES = ["side", "above", "below", "front", "behind", "two"]


@pytest.mark.parametrize("name", NAMES)
def test_each_approach_peaks_at_its_speed_and_arrives_on_time(name):
    from wbc.config.sweep import load_sweep
    from wbc.world.obstacles import ObstaclePath
    from wbc.world.scenario import load_scenario

    sc = load_scenario(ROOT / "scenarios" / "approaches" / f"{name}.yaml")
    assert len(sc.obstacles) == (2 if name == "two" else 1)
    dt = 1e-3
    t = np.arange(0.0, sc.duration, dt)
    for ob in sc.obstacles:
        path = ObstaclePath(ob)
        pos = np.array([path.at(x)[0] for x in t])
        speed = np.linalg.norm(np.diff(pos, axis=0), axis=1) / dt
        approach = (t[1:] > ob.path[1].t) & (t[1:] < A.T_ARRIVE)
        assert speed[approach].max() == pytest.approx(A.SPEED, rel=2e-3)
        assert np.linalg.norm(pos[-1] - pos[0]) < 1e-9     # leaves the way it came
        k = int(round(A.T_ARRIVE / dt))
        # (the files give positions to 0.1 mm: a tilted path's length is START to 1e-4)
        assert np.linalg.norm(pos[k] - pos[0]) == pytest.approx(A.START, abs=1e-4)
    # its sweep: every variant a valid scenario, one per speed, each obstacle at that speed
    sweep = load_sweep(ROOT / "sweeps" / "approaches" / f"{name}.yaml")
    assert len(sweep.variants) == len(A.SPEEDS)
    raw = yaml.safe_load((ROOT / "sweeps" / "approaches" / f"{name}.yaml").read_text())
    for values in raw["variants"].values():
        peaks = [1.875 * A.START / (A.T_ARRIVE - tg) for tg in values]
        assert peaks == pytest.approx(list(A.SPEEDS), rel=2e-3)


@pytest.fixture(scope="module")
def carry_box():
    """The obstacle-free carry's box track and elbow (what the tool aims and checks with)."""
    run, box = A.obstacle_free_carry()
    return run, box


def test_no_approach_strikes_the_box_at_any_sweep_speed(carry_box):
    """Every path of scenarios/approaches/, at every speed its sweep runs, keeps
    the forearm's surface BOX_CLEARANCE from the box of the obstacle-free carry;
    a path that struck the box (front at 0.3 m/s, straight in at the elbow's
    height) tested the squeeze against a blow, not the avoidance."""
    from wbc.world.scenario import load_scenario

    _, box = carry_box
    for name in NAMES:
        sc = load_scenario(ROOT / "scenarios" / "approaches" / f"{name}.yaml")
        raw = yaml.safe_load((ROOT / "sweeps" / "approaches" / f"{name}.yaml").read_text())
        for i, ob in enumerate(sc.obstacles):
            wps = [w.model_dump() for w in ob.path]
            for t_go in raw["variants"][f"obstacles[{i}].path[1].t"]:
                wps[1]["t"] = t_go
                assert A.box_clearance(wps, box) >= A.BOX_CLEARANCE, (name, t_go)


def test_the_box_check_sees_the_front_approach_that_struck_the_box(carry_box):
    """The check against a closed case: straight in front at the elbow's height
    (no tilt) the forearm's start is beside the box's far corner; at 0.3 m/s it
    reaches the box's corner while the box is still on its stand (the world saw
    it strike the box at 1.15 s), at 1.0 m/s the box has moved on."""
    from wbc.stack import load_stack

    run, box = carry_box
    q, elbow = A.elbow_at_arrival(run)
    model = load_stack(ROOT / "tasks" / "carry.yaml").robot
    model.update(q)
    d, rpy = np.array(A.APPROACHES["front"][0], float), A.APPROACHES["front"][1]
    c = A.closest_point(model, elbow, d, rpy)
    assert A.box_clearance(A.path(c, d, rpy, 0.3), box) < 0.0
    assert A.box_clearance(A.path(c, d, rpy, 1.0), box) > 0.0
    u, tilt, _ = A.clear_direction(model, elbow, d, rpy, box)
    assert tilt > 0.0 and u[2] == pytest.approx(np.sin(tilt)) and np.linalg.norm(u) == \
        pytest.approx(1.0)


def test_the_joint_margin_keeps_the_measured_joints_inside_their_limits(tmp_path):
    """From above at 0.6 m/s the avoidance holds s1 at its limit: without the
    margin the servo took the measured joint past it (1.3-1.5 mrad, partners
    1-4); with tasks/carry.yaml's margin no tick is past a limit."""
    from wbc.transport.experiments import _scenario, learn_from_teaching, partner_run
    from wbc.world.scenario import load_scenario

    stage, _ = learn_from_teaching(_scenario(None))
    sc = load_scenario(ROOT / "scenarios" / "approaches" / "above.yaml")
    run, m = partner_run("obstacle", sc, stage, 1)
    assert m["joint_limit_violations"] == 0
    lo, hi = run.joint_limits
    assert np.min(np.minimum(run.log["q"] - lo, hi - run.log["q"])) > 0.0
    # the same carry without the margin: the measured joint goes past
    stack = yaml.safe_load((ROOT / "tasks" / "carry.yaml").read_text())
    stack["robot"] = str(ROOT / "robots" / "baxter.yaml")
    for c in stack["constraints"]:
        if c["type"] == "joint_position":
            assert c["margin"] > 0
            c["margin"] = 0.0
    path = tmp_path / "carry_no_margin.yaml"
    path.write_text(yaml.safe_dump(stack))
    import wbc.transport.experiments as E

    sc2, kw = E.experiment_setup("obstacle", sc, stage)
    run0 = E.carry(sc2, stage, seed=1, stack=path, **kw)
    assert E.metrics(run0)["joint_limit_violations"] > 0
