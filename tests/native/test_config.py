"""Choosing the engine: native by default wherever it is built, ``solver:
{engine: python}`` the reference, ``engine: native`` insists; a stack the
native engine cannot run is told, never silently."""

from __future__ import annotations

import logging

import numpy as np
import pytest

import wbc.native
from wbc.errors import ConfigError
from wbc.limits import Limit
from wbc.native import NativeUnavailable
from wbc.stack import Stack, WeightedTask, load_stack
from wbc.tasks import PoseTask

STACK = """
robot: ROBOT
levels:
  - tasks:
      - type: pose
constraints:
  - type: joint_position
  - type: joint_velocity
{solver}
"""


class FloorLimit(Limit):
    """A user-defined limit the native engine has no twin of."""

    name = "floor"

    def box(self, robot, ctx):
        return np.full(robot.nv, -0.1), np.full(robot.nv, 0.1)


@pytest.mark.parametrize("name", ["basic.yaml", "avoid.yaml", "carry.yaml"])
def test_shipped_stacks_run_native(root, name):
    st = load_stack(root / "tasks" / name)
    assert st.engine == "native"
    cmd = st.step(st.robot.q_ref.copy())
    assert cmd.ok and cmd.engine == "native"


@pytest.mark.parametrize("engine,expect", [("python", "python"), ("native", "native"),
                                           ("auto", "native")])
def test_engine_selected(stack_yaml, engine, expect):
    st = load_stack(stack_yaml(STACK.format(solver=f"solver: {{engine: {engine}}}")))
    assert st.engine == expect
    assert st.step(st.robot.q_ref.copy()).engine == expect
    st.use_engine("python")
    assert st.engine == "python" and st.step(st.robot.q_ref.copy()).engine == "python"


def test_unknown_engine_is_a_config_error(stack_yaml):
    with pytest.raises(ConfigError) as e:
        load_stack(stack_yaml(STACK.format(solver="solver: {engine: cuda}")))
    assert "solver.engine" in str(e.value) and "cuda" in str(e.value)


def test_unavailable_extension(stack_yaml, monkeypatch, caplog):
    """Not built: ``engine: native`` is a ConfigError saying how to build it; the
    default runs the Python engine, says so once per process, and every
    Command says which engine ran."""
    monkeypatch.setattr(wbc.native, "_ext", None)
    monkeypatch.setattr(wbc.native, "_IMPORT_ERROR", "No module named '_wbc_native'")
    monkeypatch.setattr(wbc.native, "_warned", set())
    with pytest.raises(ConfigError) as e:
        load_stack(stack_yaml(STACK.format(solver="solver: {engine: native}")))
    msg = str(e.value)
    assert "solver.engine" in msg and "not importable" in msg and "build.py" in msg
    with caplog.at_level(logging.WARNING, logger="wbc.native"):
        stacks = [load_stack(stack_yaml(STACK.format(solver=""))) for _ in range(3)]
    told = [r for r in caplog.records if r.name == "wbc.native"]
    assert len(told) == 1 and "Python engine" in told[0].getMessage() \
        and "not importable" in told[0].getMessage()
    for st in stacks:
        assert st.engine == "python"
        assert st.step(st.robot.q_ref.copy()).engine == "python"


def test_unsupported_limit_falls_back_with_a_warning(root, monkeypatch, caplog):
    """A limit with no native twin: ``native`` refuses naming it; ``auto`` runs
    the whole stack on the Python engine and says why."""
    from wbc.robot import load_robot

    monkeypatch.setattr(wbc.native, "_warned", set())
    robot = load_robot(root / "robots" / "baxter.yaml")
    levels = [[WeightedTask(PoseTask(robot, robot.config.ee_frame))]]
    with pytest.raises(NativeUnavailable, match="'floor'.*FloorLimit"):
        Stack(robot, levels, [FloorLimit()], engine="native")
    with caplog.at_level(logging.WARNING, logger="wbc.native"):
        st = Stack(robot, levels, [FloorLimit()])
    assert st.engine == "python"
    assert any("FloorLimit" in r.getMessage() for r in caplog.records)
    cmd = st.step(robot.q_ref.copy())
    assert cmd.ok and cmd.engine == "python" and np.all(np.abs(cmd.q_dot) <= 0.1 + 1e-9)
