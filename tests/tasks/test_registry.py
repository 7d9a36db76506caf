"""Task types are an open set: a user's task, in the user's own file, works from
Python and from a stack YAML (``plugins:``) with no edit in wbc/."""

from __future__ import annotations

import textwrap

import numpy as np
import pytest
import yaml

from tests.conftest import ROOT
from wbc import ConfigError, load_stack
from wbc.tasks import task_types
from wbc.tasks.registry import register_task, task_class, type_of

# a user's task type, as a user would write it in their own file
USER_TASK = textwrap.dedent('''
    """Keep a frame at a height: ``J_z q' = K (z_d - z)`` (world, m)."""
    from typing import Literal

    import numpy as np
    import pinocchio as pin

    from wbc.tasks import Task, TaskConfig, register_task


    class HeightConfig(TaskConfig):
        type: Literal["{name}"] = "{name}"
        frame: str
        height: float
        gain: float = 2.0


    @register_task("{name}", config=HeightConfig)
    class HeightTask(Task):
        def __init__(self, robot, frame, height, gain=2.0, name="{name}"):
            self.name = name
            self.frame_id = robot.frame_id(frame)
            self.height, self.gain = height, gain

        def compute_error(self, robot, ctx=None):
            return np.array([self.height - robot.frame_pose(self.frame_id).translation[2]])

        def compute_jacobian(self, robot, ctx=None):
            J = pin.getFrameJacobian(robot.model, robot.data, self.frame_id,
                                     pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
            return J[2:3]

        def compute_rows(self, robot, ctx=None):
            return self.compute_jacobian(robot), self.gain * self.compute_error(robot)
''')


def _stack_file(tmp_path, name, plugins, height=0.3, extra=None):
    data = {
        "robot": str(ROOT / "robots" / "baxter.yaml"),
        "plugins": plugins,
        "levels": [{"tasks": [{"type": name, "frame": "right_gripper", "height": height,
                               "gain": 5.0}]},
                   {"tasks": [{"type": "posture", "weight": 0.01,
                               "joints": ["right_s0", "right_s1", "right_e0", "right_e1",
                                          "right_w0", "right_w1", "right_w2"]}]}],
        "constraints": [{"type": "joint_position"}, {"type": "joint_velocity"}],
        **(extra or {}),
    }
    p = tmp_path / "stack.yaml"
    p.write_text(yaml.safe_dump(data))
    return p


def test_a_user_task_from_its_own_file_in_yaml(tmp_path):
    (tmp_path / "height.py").write_text(USER_TASK.format(name="height_yaml"))
    stack = load_stack(_stack_file(tmp_path, "height_yaml", ["height.py"], height=0.25))
    task = stack.task("height_yaml")
    assert type_of(task) == "height_yaml" and "height_yaml" in task_types()
    q = stack.robot.neutral()
    for _ in range(300):
        cmd = stack.step(q)
        assert cmd.ok, cmd.message
        q = cmd.q_target
    stack.robot.update(q)
    assert stack.robot.ee_pose().translation[2] == pytest.approx(0.25, abs=1e-5)
    # loading it again (the plugin file imported once) gives the same type
    assert type(load_stack(tmp_path / "stack.yaml").task("height_yaml")) is type(task)


def test_a_user_task_from_python(tmp_path, baxter):
    import importlib.util

    f = tmp_path / "height_py.py"
    f.write_text(USER_TASK.format(name="height_py"))
    spec = importlib.util.spec_from_file_location("user_height_py", f)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    from wbc import Stack

    task = mod.HeightTask(baxter, "right_gripper", 0.2)
    stack = Stack(baxter, [[task]])
    assert stack.task("height_py") is task and task_class("height_py") is mod.HeightTask
    q = baxter.neutral()
    cmd = stack.step(q)
    assert cmd.ok and np.abs(cmd.q_dot).max() > 0


def test_an_unknown_task_type_lists_the_known_ones(tmp_path):
    p = _stack_file(tmp_path, "heigth", [])
    with pytest.raises(ConfigError) as exc:
        load_stack(p)
    err = exc.value
    assert err.file == str(p) and err.field == "levels[0].tasks[0].type" and err.value == "heigth"
    for known in ("pose", "position", "orientation", "relative_pose", "com", "posture",
                  "damping", "repulsion", "self_collision"):
        assert known in str(err)
    with pytest.raises(KeyError, match="known types: .*posture"):
        task_class("heigth")


@pytest.mark.parametrize("plugins, words", [(["missing.py"], "plugin file not found"),
                                            (["no_such_module_xyz"], "cannot import"),
                                            (["broken.py"], "ZeroDivisionError")])
def test_bad_plugins_name_the_file_and_entry(tmp_path, plugins, words):
    (tmp_path / "broken.py").write_text("x = 1 / 0\n")
    p = _stack_file(tmp_path, "pose", plugins)
    with pytest.raises(ConfigError) as exc:
        load_stack(p)
    assert exc.value.field == "plugins[0]" and exc.value.file == str(p) and words in str(exc.value)


def test_a_name_is_registered_once():
    from wbc.config.task import TaskConfig
    from wbc.tasks import PoseTask

    class Other(PoseTask):
        pass

    with pytest.raises(ValueError, match="already registered"):
        register_task("pose", config=TaskConfig)(Other)
    # an unregistered subclass is not its parent's type (the native engine
    # refuses it rather than run the parent's rows)
    assert type_of(Other.__new__(Other)) is None
    assert task_class("pose") is PoseTask
