"""``wbc check FILE``: validate a configuration file without running anything.

The kind is told from the file's top-level keys: a stack (``levels``), a robot
description (``controlled_joints``), a scenario (``box``) or a perception
config (``self_filter``, or any of its sections when that key is left to its
default).  Validation is the same as at load time, including names checked
against the robot (joints, frames, links); with ``build_world=True`` a scenario
also builds its world (no simulation step, no rendering), which checks what only
the built world can: the robot file, the initial joints against its limits and
the box placement at the pad.
"""

from __future__ import annotations

import importlib
from pathlib import Path

from wbc.config.loader import load_yaml
from wbc.errors import ConfigError

#: kind -> (marker key, "module:function" that loads and validates a file)
KINDS: dict[str, tuple[str, str]] = {
    "stack": ("levels", "wbc.stack:load_stack"),
    "robot": ("controlled_joints", "wbc.robot.model:load_robot"),
    "scenario": ("box", "wbc.world.scenario:load_scenario"),
    "perception": ("self_filter", "wbc.perception.config:load_perception_config"),
    # (wbc sweep) every variant validated as a scenario; no world built, no Ray started
    "sweep": ("experiments", "wbc.config.sweep:load_sweep"),
}


def _kind_of(data: object) -> str | None:
    """The kind told from a file's top-level keys, or None."""
    if not isinstance(data, dict):
        return None
    for kind, (marker, _) in KINDS.items():
        if marker in data:
            return kind
    # a perception file may leave its marker key to its default
    from wbc.perception.config import PerceptionConfig

    return "perception" if set(data) & set(PerceptionConfig.model_fields) else None


def check_file(path: str | Path, build_world: bool = False) -> str:
    """Validate ``path``; return its kind (``"scenario, world built"`` when
    ``build_world`` built it); raise :class:`ConfigError` if it is wrong."""
    kind = _kind_of(load_yaml(path))
    if kind is None:
        markers = ", ".join(f"'{m}' ({k})" for k, (m, _) in KINDS.items())
        raise ConfigError(f"cannot tell what this file is: expected one of the keys {markers}",
                          file=path)
    mod, fn = KINDS[kind][1].split(":")
    try:
        load = getattr(importlib.import_module(mod), fn)
    except (ImportError, AttributeError):
        raise ConfigError(f"{kind} files cannot be checked: {mod} is not available",
                          file=path) from None
    load(path)
    if kind == "scenario" and build_world:
        _build_world(path)
        return "scenario, world built"
    return kind


def _build_world(path: str | Path) -> None:
    """Build (and close) the scenario's world; any failure becomes a ConfigError."""
    from wbc.errors import WbcError
    from wbc.world.world import World

    try:
        World(path, camera=False, record=False).close()
    except WbcError:
        raise
    except Exception as exc:
        raise ConfigError(f"its world cannot be built: {type(exc).__name__}: {exc}",
                          file=path) from None
