"""Saving and loading learned models: versioned JSON, clear errors."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from wbc.errors import ConfigError
from wbc.learning import (
    DMP,
    FusionConfig,
    LearnConfig,
    StagePrimitive,
    learn_carry,
    learn_move,
    load_dmp,
    load_stage,
    save_dmp,
    save_stage,
)
from wbc.learning.force import ForceDMP
from wbc.learning.model_io import VERSION

CFG = LearnConfig(fusion=FusionConfig(n_components=6))


@pytest.fixture(scope="module")
def carry(demos4) -> StagePrimitive:
    return learn_carry(demos4, CFG)


def test_stage_round_trip_runs_identically(tmp_path: Path, carry: StagePrimitive) -> None:
    carry.reset(goal=carry.learned_task.goal + 0.02, force_goal=25.0)
    try:
        path = save_stage(carry, tmp_path / "models" / "carry.json")
        data = json.loads(path.read_text())
        assert data["format"] == "wbc.learning.stage" and data["version"] == VERSION
        assert data["dmps"]["position"]["K"] == 156.25
        assert len(data["dmps"]["force"]["weights"][0]) == 40
        back = load_stage(path)
    finally:
        carry.reset(carry.learned_task)
    assert back.kind == "carry" and isinstance(back.force, ForceDMP)
    # the saved (generalised) task is the current one; the learned one is kept too
    assert back.task.force_goal == 25.0
    np.testing.assert_allclose(back.learned_task.goal, carry.learned_task.goal)
    back.reset(back.learned_task)
    a, b = carry.rollout(0.01), back.rollout(0.01)
    np.testing.assert_array_equal(a.position, b.position)
    np.testing.assert_array_equal(a.force, b.force)
    np.testing.assert_array_equal(a.quaternion, b.quaternion)
    # the GMR fusion, with its covariance, survives the trip
    np.testing.assert_allclose(back.fusion.cov, carry.fusion.cov, atol=1e-12)
    assert back.config == carry.config
    back.reset()
    for _ in range(5):
        back.step(0.01)


def test_move_stage_round_trip(tmp_path: Path, demos4) -> None:
    mv = learn_move(demos4, CFG)
    back = StagePrimitive.load(mv.save(tmp_path / "move.json"))
    a, b = mv.rollout(0.01), back.rollout(0.01)
    np.testing.assert_allclose(b.quaternion, a.quaternion, atol=1e-14)
    np.testing.assert_allclose(b.angular_velocity, a.angular_velocity, atol=1e-12)
    np.testing.assert_array_equal(back.chart_reference, mv.chart_reference)


def test_dmp_round_trip(tmp_path: Path) -> None:
    t = np.linspace(0.0, 1.0, 200)
    f = ForceDMP(N=30.0).fit(t, 10.0 + 5.0 * np.sin(np.pi * t) ** 2)
    back = load_dmp(save_dmp(f, tmp_path / "f.json"))
    assert isinstance(back, ForceDMP) and back.N == 30.0 and back.M == 225.0
    np.testing.assert_array_equal(back.rollout(0.01).y, f.rollout(0.01).y)
    d = DMP(2, scaling="similarity").fit(t, np.column_stack([t, t**2]))
    back = load_dmp(save_dmp(d, tmp_path / "d.json"))
    assert type(back) is DMP and back.scaling == "similarity"


def _saved(tmp_path: Path, carry: StagePrimitive) -> tuple[Path, dict]:
    path = save_stage(carry, tmp_path / "c.json")
    return path, json.loads(path.read_text())


def test_newer_version_is_refused(tmp_path: Path, carry: StagePrimitive) -> None:
    path, data = _saved(tmp_path, carry)
    data["version"] = VERSION + 1
    path.write_text(json.dumps(data))
    with pytest.raises(ConfigError) as info:
        load_stage(path)
    assert info.value.field == "version" and "newer wbc" in str(info.value)


@pytest.mark.parametrize(("edit", "field"), [
    (lambda d: d.pop("format"), "format"),
    (lambda d: d.update(kind="lift"), "kind"),
    (lambda d: d["dmps"]["position"].pop("weights"), "dmps.position.weights"),
    (lambda d: d["dmps"]["force"].update(weights=[[1.0, 2.0]]), "dmps.force"),
    (lambda d: d["dmps"]["force"].update(type="dmp"), "dmps.force.type"),
    (lambda d: d["config"].update(n_basis=1), "config.n_basis"),
    (lambda d: d["fusion"].pop("priors"), "fusion.priors"),
    (lambda d: d["learned_task"].update(goal=[1.0, 2.0]), "learned_task.goal"),
])
def test_malformed_files_name_the_field(tmp_path: Path, carry: StagePrimitive, edit,
                                        field: str) -> None:
    path, data = _saved(tmp_path, carry)
    edit(data)
    path.write_text(json.dumps(data))
    with pytest.raises(ConfigError) as info:
        load_stage(path)
    assert info.value.field == field
    assert "c.json" in str(info.value)


def test_not_json_or_missing(tmp_path: Path) -> None:
    p = tmp_path / "x.json"
    p.write_text("{ not json")
    with pytest.raises(ConfigError, match="not valid JSON at line 1"):
        load_stage(p)
    with pytest.raises(ConfigError, match="not found"):
        load_stage(tmp_path / "nope.json")
    p.write_text(json.dumps({"format": "wbc.learning.dmp", "version": 1}))
    with pytest.raises(ConfigError, match="not a wbc.learning.stage file"):
        load_stage(p)
