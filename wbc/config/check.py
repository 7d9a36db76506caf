"""``wbc check FILE``: validate a configuration file without running anything.

The kind is told from the file's top-level keys: a stack (``levels``), a robot
description (``controlled_joints``), a scenario (``box``) or a perception
config (``self_filter``).  Validation is the same as at load time,
including names checked against the robot (joints, frames, links).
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
}


def check_file(path: str | Path) -> str:
    """Validate ``path``; return its kind; raise :class:`ConfigError` if it is wrong."""
    data = load_yaml(path)
    for kind, (marker, loader) in KINDS.items():
        if marker in data:
            mod, fn = loader.split(":")
            try:
                load = getattr(importlib.import_module(mod), fn)
            except (ImportError, AttributeError):
                raise ConfigError(f"{kind} files cannot be checked: {mod} is not available",
                                  file=path) from None
            load(path)
            return kind
    markers = ", ".join(f"'{m}' ({k})" for k, (m, _) in KINDS.items())
    raise ConfigError(f"cannot tell what this file is: expected one of the keys {markers}",
                      file=path)
