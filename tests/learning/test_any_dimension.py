"""DMPs and stages of any dimension, in the user's units (issue 18)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from wbc.errors import ConfigError
from wbc.learning import Demonstration, learn_carry, learn_move, load_demo, load_stage, save_demo


def _demos(n_dims: int, scale: float, n: int = 4) -> list[tuple[np.ndarray, np.ndarray]]:
    rng = np.random.default_rng(n_dims)
    out = []
    for _ in range(n):
        t = np.linspace(0.0, 2.0 + 0.2 * rng.uniform(), 300)
        u = t / t[-1]
        mj = 10 * u**3 - 15 * u**4 + 6 * u**5
        ends = rng.normal(size=(2, n_dims)) * 0.01 + np.array([np.zeros(n_dims),
                                                                np.arange(1, n_dims + 1)])
        y = ends[0] + np.outer(mj, ends[1] - ends[0]) + 0.2 * np.outer(np.sin(np.pi * mj),
                                                                       np.ones(n_dims))
        out.append((t, scale * y))
    return out


@pytest.mark.parametrize("n_dims", [1, 2, 5])
def test_move_stage_of_any_dimension_in_millimetres(n_dims: int, tmp_path: Path) -> None:
    demos = _demos(n_dims, scale=1000.0)  # millimetres: no metres check without a robot
    stage = learn_move(demos)
    assert stage.position.n_dims == n_dims
    s = stage.step(0.01)
    assert s.position.shape == (n_dims,) and s.quaternion is None
    goal = stage.learned_task.goal + 20.0
    stage.reset(goal=goal)
    traj = stage.rollout(0.01, t_end=1.5 * stage.duration)
    rng = np.ptp(stage.fusion.mean, axis=0).max()
    assert np.abs(traj.position[-1] - goal).max() < 1e-3 * rng
    back = load_stage(stage.save(tmp_path / "m.json"))
    np.testing.assert_allclose(back.rollout(0.01).position, stage.rollout(0.01).position,
                               rtol=1e-12)


def test_carry_stage_with_a_planar_position() -> None:
    demos = [(t, y, None, 20.0 + 3.0 * np.sin(np.pi * t / t[-1]) ** 2)
             for t, y in _demos(2, scale=1.0)]
    stage = learn_carry(demos)
    s = stage.step(0.01)
    assert s.position.shape == (2,) and isinstance(s.force, float)


def test_files_of_any_dimension_and_the_robot_workspace_check(tmp_path: Path) -> None:
    t = np.linspace(0.0, 1.0, 50)
    y = np.column_stack([t * 400.0, t * 300.0, t * 200.0, t * 100.0])  # mm, 4-D
    d = Demonstration.from_arrays(t, y)  # arrays: the user's units, no check
    back = load_demo(save_demo(d, tmp_path / "d4.csv"))
    np.testing.assert_array_equal(back.position, y)
    assert "p3" in (tmp_path / "d4.csv").read_text().splitlines()[2]
    planar = load_demo(save_demo(Demonstration.from_arrays(t, y[:, :2]), tmp_path / "d2.npz"))
    assert planar.position.shape == (50, 2)
    # an EE position (x, y, z in the file format) is a robot's: in mm it is refused
    with pytest.raises(ConfigError) as info:
        load_demo(save_demo(Demonstration.from_arrays(t, y[:, :3]), tmp_path / "ee.csv"))
    assert "robot-workspace check" in str(info.value) and info.value.value == 400.0
