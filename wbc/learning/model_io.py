"""Saving and loading learned models: a versioned JSON file.

Learning (teaching, GMR, fitting) and execution (the control loop) can then run at
different times and in different processes.  This module holds the file itself
(the versioned envelope, written atomically, read with clear errors), the DMP
files (:func:`save_dmp`, :func:`load_dmp`) and the readers of the parts of a stage
file; a stage writes and reads itself with them
(:meth:`wbc.learning.stage.StagePrimitive.to_dict`, :func:`wbc.learning.stage.save_stage`,
:func:`wbc.learning.stage.load_stage`).  A stage file holds everything needed to
run it, and to show how it was learned::

    {
      "format": "wbc.learning.stage", "version": 1, "wbc_version": "0.1.0",
      "kind": "carry", "duration": 4.02,
      "dmps": {"position": {...}, "orientation": null, "force": {...}},
      "orientation": null | {"start": [x, y, z, w], "goal": [x, y, z, w]},
      "carry_orientation": null | [x, y, z, w],
      "chart_reference": null | [x, y, z, w],
      "task": {...}, "learned_task": {...},
      "config": {...LearnConfig...},
      "fusion": null | {"names": [...], "priors": [...], "means": [...], ...}
    }

Each DMP entry has its gains (``D``, ``K``, ``alpha_phase``, ``alpha_goal``), its
basis (``n_basis``, ``overlap``), the weights ``w`` of (A4), the demonstration's
start, goal and range, which dimensions are goal-scaled, and the current start,
goal and ``tau`` [s].  The GMR fusion is stored as its mixture parameters (priors,
means, covariances in SI units), from which the mean and covariance curves are
recomputed.  A file of a newer format version is refused with a clear error; a
malformed file raises :class:`wbc.errors.ConfigError` naming the field.
"""

from __future__ import annotations

import json
import os
import tempfile
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import ValidationError

from wbc.config.learning import LearnConfig
from wbc.errors import ConfigError
from wbc.learning.dmp import DMP
from wbc.learning.force import ForceDMP
from wbc.learning.gmr_fusion import Fusion
from wbc.learning.stage_data import StageTask

STAGE_FORMAT = "wbc.learning.stage"
DMP_FORMAT = "wbc.learning.dmp"
#: bump when the layout changes; readers accept this version and older ones
VERSION = 1


def _wbc_version() -> str:
    try:
        from wbc import __version__

        return str(__version__)
    except ImportError:  # pragma: no cover
        return "unknown"


def write_model_file(data: dict[str, Any], path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as fh:
            json.dump(data, fh, indent=1)
            fh.write("\n")
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def read_model_file(path: Path, fmt: str) -> dict[str, Any]:
    if not path.is_file():
        raise ConfigError("file not found", file=path)
    try:
        data = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise ConfigError(f"not valid JSON at line {exc.lineno}, column {exc.colno}: {exc.msg}",
                          file=path) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"cannot read: {exc}", file=path) from None
    if not isinstance(data, dict):
        raise ConfigError("the top level must be a JSON object", file=path)
    if data.get("format") != fmt:
        raise ConfigError(f"not a {fmt} file", file=path, field="format",
                          value=data.get("format"), has_value=True)
    version = data.get("version")
    if not isinstance(version, int) or version < 1:
        raise ConfigError("missing or bad format version", file=path, field="version",
                          value=version, has_value=True)
    if version > VERSION:
        raise ConfigError(f"written by a newer wbc (format version {version}); this wbc "
                          f"reads versions up to {VERSION}", file=path, field="version",
                          value=version)
    return data


def dmp_from_data(data: Any, path: Path, field: str, force: bool = False) -> DMP:
    if not isinstance(data, dict):
        raise ConfigError("expected a DMP object", file=path, field=field, value=data,
                          has_value=True)
    try:
        dmp = DMP.from_dict(data)
    except KeyError as exc:
        raise ConfigError("missing key", file=path, field=f"{field}.{exc.args[0]}") from None
    except (TypeError, ValueError) as exc:
        raise ConfigError(str(exc), file=path, field=field) from None
    if force and not isinstance(dmp, ForceDMP):
        raise ConfigError("expected a force DMP (type 'force')", file=path, field=f"{field}.type",
                          value=data.get("type"), has_value=True)
    return dmp


def header(fmt: str) -> dict[str, Any]:
    """The first entries of a model file: ``format``, ``version``, who wrote it and when."""
    return {"format": fmt, "version": VERSION, "wbc_version": _wbc_version(),
            "created": datetime.now(timezone.utc).isoformat(timespec="seconds")}


# -------------------------------------------------------------------------- DMPs
def save_dmp(dmp: DMP, path: str | Path) -> Path:
    """Write one DMP (or force DMP) to a versioned JSON file."""
    return write_model_file({**header(DMP_FORMAT), "dmp": dmp.to_dict()}, Path(path))


def load_dmp(path: str | Path) -> DMP:
    """Read a file written by :func:`save_dmp`."""
    path = Path(path)
    data = read_model_file(path, DMP_FORMAT)
    return dmp_from_data(data.get("dmp"), path, "dmp")


# ------------------------------------------------------- the parts of a stage file
def task_to_dict(task: StageTask) -> dict[str, Any]:
    def arr(v: Any) -> Any:
        return None if v is None else np.asarray(v, dtype=float).tolist()

    return {"start": arr(task.start), "goal": arr(task.goal), "duration": task.duration,
            "start_orientation": arr(task.start_orientation),
            "goal_orientation": arr(task.goal_orientation),
            "orientation": arr(task.orientation), "force_start": task.force_start,
            "force_goal": task.force_goal}


def task_from_dict(data: Any, path: Path, field: str) -> StageTask:
    if not isinstance(data, dict):
        raise ConfigError("expected a task object", file=path, field=field)

    def arr(key: str, n: int, required: bool = False) -> Any:
        v = data.get(key)
        if v is None:
            if required:
                raise ConfigError("missing value", file=path, field=f"{field}.{key}")
            return None
        a = np.asarray(v, dtype=float)
        if a.shape != (n,) or not np.all(np.isfinite(a)):
            raise ConfigError(f"expected {n} finite numbers", file=path,
                              field=f"{field}.{key}", value=v)
        return a

    try:
        duration = float(data["duration"])
    except (KeyError, TypeError, ValueError):
        raise ConfigError("expected a duration in seconds", file=path,
                          field=f"{field}.duration", value=data.get("duration"),
                          has_value=True) from None
    fs, fg = data.get("force_start"), data.get("force_goal")
    return StageTask(start=arr("start", 3, True), goal=arr("goal", 3, True), duration=duration,
                     start_orientation=arr("start_orientation", 4),
                     goal_orientation=arr("goal_orientation", 4),
                     orientation=arr("orientation", 4),
                     force_start=None if fs is None else float(fs),
                     force_goal=None if fg is None else float(fg))


def config_from_data(data: Any, path: Path, field: str = "config") -> LearnConfig:
    """The :class:`LearnConfig` stored in a model file; ConfigError naming the field."""
    try:
        return LearnConfig.model_validate(data or {})
    except ValidationError as exc:
        err = exc.errors()[0]
        loc = ".".join(str(p) for p in err.get("loc", ()))
        raise ConfigError(err.get("msg", "invalid"), file=path, field=f"{field}.{loc}",
                          value=err.get("input"), has_value=True) from None


def fusion_from_data(data: Any, path: Path, field: str = "fusion") -> Fusion:
    """The GMR :class:`Fusion` stored in a model file; ConfigError naming the field."""
    try:
        return Fusion.from_dict(data)
    except KeyError as exc:
        raise ConfigError("missing key", file=path, field=f"{field}.{exc.args[0]}") from None
    except (TypeError, ValueError, np.linalg.LinAlgError) as exc:
        raise ConfigError(str(exc), file=path, field=field) from None
