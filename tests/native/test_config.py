"""Choosing the engine in a stack YAML: ``solver: {engine: native}``."""

from __future__ import annotations

import pytest

import wbc.native
from wbc.errors import ConfigError
from wbc.stack import load_stack

NATIVE = """
robot: ROBOT
levels:
  - tasks:
      - type: pose
constraints:
  - type: joint_position
  - type: joint_velocity
solver:
  engine: {engine}
{extra}
"""


def test_shipped_stacks_default_to_python(root):
    for name in ("basic.yaml", "avoid.yaml"):
        assert load_stack(root / "tasks" / name).engine == "python"


def test_native_selected(stack_yaml):
    st = load_stack(stack_yaml(NATIVE.format(engine="native", extra="")))
    assert st.engine == "native"
    st.use_engine("python")
    assert st.engine == "python"


def test_unknown_engine_is_a_config_error(stack_yaml):
    with pytest.raises(ConfigError) as e:
        load_stack(stack_yaml(NATIVE.format(engine="cuda", extra="")))
    assert "solver.engine" in str(e.value) and "cuda" in str(e.value)


@pytest.mark.parametrize("extra,what", [
    ("  backend: osqp", "proxsuite only"),
])
def test_unsupported_solver(stack_yaml, extra, what):
    text = NATIVE.format(engine="native", extra="").rstrip() + "\n" + extra + "\n"
    with pytest.raises(ConfigError) as e:
        load_stack(stack_yaml(text))
    assert "solver.engine" in str(e.value) and what in str(e.value)


def test_unsupported_constraint(stack_yaml):
    text = NATIVE.format(engine="native", extra="").replace(
        "  - type: joint_velocity", "  - type: joint_velocity\n  - type: collision_damper")
    with pytest.raises(ConfigError) as e:
        load_stack(stack_yaml(text))
    assert "collision_damper" in str(e.value) and "solver.engine" in str(e.value)


def test_unavailable_extension_is_a_clear_error(stack_yaml, monkeypatch):
    monkeypatch.setattr(wbc.native, "_ext", None)
    monkeypatch.setattr(wbc.native, "_IMPORT_ERROR", "No module named '_wbc_native'")
    with pytest.raises(ConfigError) as e:
        load_stack(stack_yaml(NATIVE.format(engine="native", extra="")))
    msg = str(e.value)
    assert "solver.engine" in msg and "not importable" in msg and "build.py" in msg
