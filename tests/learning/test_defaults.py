"""The fit defaults (LearnConfig) as measured: a goal moved 20 mm is reached within
0.1 % of the motion's range when ``finished`` fires, and stays there (issue 18)."""

from __future__ import annotations

import numpy as np
import pytest

from wbc.bench.learning import handwriting_demos
from wbc.learning import FusionConfig, LearnConfig, learn_move


def _goal_errors(stage, shift: np.ndarray) -> tuple[float, float, float]:
    """Distance to the moved goal when finished fires and after (to 3 tau), and the speed
    left when it fires, all through the control-loop path (``step``)."""
    goal = stage.learned_task.goal + shift
    stage.reset(stage.learned_task, goal=goal)
    at_finish = after = speed = None
    for _ in range(int(3 * stage.duration / 0.01)):
        s = stage.step(0.01)
        if s.finished and at_finish is None:
            at_finish = float(np.linalg.norm(s.position - goal))
            speed = float(np.linalg.norm(s.velocity))
            after = 0.0
        if at_finish is not None:
            after = max(after, float(np.linalg.norm(s.position - goal)))
    stage.reset(stage.learned_task)
    return at_finish, after, speed


@pytest.mark.parametrize("multimodal", [False, True], ids=["one-start", "multi-modal"])
def test_a_moved_goal_is_reached_when_finished_and_kept(multimodal: bool) -> None:
    demos = handwriting_demos(3 if not multimodal else 9, multimodal=multimodal)
    rng = np.ptp(np.vstack([y for _, y in demos]), axis=0).max()
    stage = learn_move(demos)  # the defaults
    old = learn_move(demos, LearnConfig(tail_weight=1.0, goal_response="spring",
                                        fusion=FusionConfig(hold=0.05, anchor=0.0)))
    for shift in ([20.0, 0.0], [0.0, -20.0], [-14.1, 14.1]):
        fin, after, speed = _goal_errors(stage, np.array(shift))
        assert fin < 1e-3 * rng and after < 1e-3 * rng, (shift, fin, after, rng)
        assert speed < 0.2  # mm/s (the issue: 5 mm/s left)
    worst_old = max(_goal_errors(old, np.array(s))[0] for s in ([20.0, 0.0], [0.0, -20.0]))
    assert worst_old > 1e-3 * rng  # the settings before issue 18 were short of it


def test_the_defaults_reproduce_the_fused_mean_closely() -> None:
    demos = handwriting_demos(5)
    stage = learn_move(demos)
    f = stage.fusion
    roll = stage.position.rollout(f.t[1] - f.t[0])
    rms = np.sqrt(np.mean(np.sum((roll.y - f.mean) ** 2, axis=1)))
    assert rms < 0.05  # mm (bench: 0.008 mean, 0.02 worst over 12 shapes)
