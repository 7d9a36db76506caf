"""``wbc check FILE``: validate a configuration file without running anything.

Each kind of file is one entry of :data:`KINDS`: the top-level key that marks
it, its schema (to tell a file that leaves its marker to its default) and the
function that loads it as the program does.  Checking a file *is* loading it
that way, so ``wbc check`` accepts exactly what a run accepts:

- a stack (``levels``): :func:`wbc.stack.load_stack`, names checked against
  its robot;
- a robot description (``controlled_joints``): :func:`wbc.robot.model.load_robot`;
- a scenario (``box``): :func:`wbc.world.world.check_scenario`, which builds
  its world (no simulation step, no camera): the robot file, the initial joints
  against its limits, the box at the pad and above the floor, the model MuJoCo
  compiles;
- a perception config (``self_filter``): :func:`wbc.perception.pipeline.load_perception`,
  frame names checked against the robot (``robot``, default
  :data:`DEFAULT_ROBOT`, the default scenario's);
- a sweep (``experiments``): :func:`wbc.config.sweep.load_sweep`, every
  variant validated as a scenario (no world built, no Ray started);
- the carry loop's settings (``sag_gain``): :func:`wbc.config.carry.load_carry_config`.

Every error is a :class:`wbc.errors.ConfigError` naming file, field and value.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from wbc.config.loader import load_yaml
from wbc.config.scenario import REPO_ROOT
from wbc.errors import ConfigError
from wbc.robot.model import load_robot

#: the robot perception files are checked against unless told otherwise
DEFAULT_ROBOT = REPO_ROOT / "robots" / "baxter.yaml"


@dataclass(frozen=True)
class Kind:
    """A kind of configuration file.  ``marker``: a top-level key only this kind
    has; ``schema``: ``"module:Class"`` of its pydantic schema (a file without
    the marker whose keys are all fields of one schema is of that kind);
    ``load``: ``"module:function"`` that loads and validates a file as the
    program does, called as ``load(path)``, or ``load(path, robot)`` with a
    :class:`wbc.robot.model.RobotModel` when ``robot`` is true."""

    marker: str
    schema: str
    load: str
    robot: bool = False


#: kind name -> how to tell and load it; adding a kind is one entry
KINDS: dict[str, Kind] = {
    "stack": Kind("levels", "wbc.config.stack:StackConfig", "wbc.stack:load_stack"),
    "robot": Kind("controlled_joints", "wbc.config.robot:RobotConfig",
                  "wbc.robot.model:load_robot"),
    "scenario": Kind("box", "wbc.config.scenario:Scenario", "wbc.world.world:check_scenario"),
    "perception": Kind("self_filter", "wbc.config.perception:PerceptionConfig",
                       "wbc.perception.pipeline:load_perception", robot=True),
    # every variant validated as a scenario; no world built, no Ray started
    "sweep": Kind("experiments", "wbc.config.sweep:SweepConfig", "wbc.config.sweep:load_sweep"),
    "carry": Kind("sag_gain", "wbc.config.carry:CarryConfig",
                  "wbc.config.carry:load_carry_config"),
}


def _resolve(ref: str, path: str | Path) -> Any:
    mod, name = ref.split(":")
    try:
        return getattr(importlib.import_module(mod), name)
    except (ImportError, AttributeError):
        raise ConfigError(f"cannot be checked: {ref} is not available", file=path) from None


def kind_of(data: dict[str, Any], path: str | Path) -> str:
    """The kind of a file of top-level ``data``: the kind whose marker it has,
    else the one kind whose schema has all its keys; a ConfigError if none."""
    for name, kind in KINDS.items():
        if kind.marker in data:
            return name
    fits = [name for name, kind in KINDS.items()
            if data and set(data) <= set(_resolve(kind.schema, path).model_fields)]
    if len(fits) == 1:
        return fits[0]
    markers = ", ".join(f"'{k.marker}' ({name})" for name, k in KINDS.items())
    raise ConfigError(f"cannot tell what this file is: expected one of the keys {markers}",
                      file=path)


def check_file(path: str | Path, robot: str | Path | None = None) -> str:
    """Validate ``path`` as the program loads it; return its kind; raise
    :class:`ConfigError` if it is wrong.  ``robot``: the robot description a
    perception config is checked against (default :data:`DEFAULT_ROBOT`)."""
    name = kind_of(load_yaml(path), path)
    kind = KINDS[name]
    load = _resolve(kind.load, path)
    if kind.robot:
        load(path, load_robot(robot or DEFAULT_ROBOT))
    else:
        load(path)
    return name
