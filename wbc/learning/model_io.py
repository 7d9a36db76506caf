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
from typing import Any, TypeVar

import numpy as np
from pydantic import BaseModel, ValidationError

from wbc.config.learning import DMPModel, FusionModel, LearnConfig
from wbc.config.loader import validation_to_config_error
from wbc.errors import ConfigError
from wbc.learning.dmp import DMP
from wbc.learning.force import ForceDMP
from wbc.learning.gmr_fusion import Fusion
from wbc.learning.stage_data import StageTask

STAGE_FORMAT = "wbc.learning.stage"
DMP_FORMAT = "wbc.learning.dmp"
#: bump when the layout changes; readers accept this version and older ones
#: (2: start/goal velocity, approximator, goal response, the GMR anchors; a version-1
#: file reads as it was written: rbfn, the spring goal response, no anchors)
VERSION = 2

M = TypeVar("M", bound=BaseModel)


def _wbc_version() -> str:
    try:
        from wbc import __version__

        return str(__version__)
    except ImportError:  # pragma: no cover
        return "unknown"


def header(fmt: str) -> dict[str, Any]:
    """The first entries of a model file: ``format``, ``version``, who wrote it and when."""
    return {"format": fmt, "version": VERSION, "wbc_version": _wbc_version(),
            "created": datetime.now(timezone.utc).isoformat(timespec="seconds")}


def write_model_file(data: dict[str, Any], path: Path) -> Path:
    """Write ``data`` as JSON to ``path`` atomically (a temporary file, then a rename)."""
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
    """Read a model file of format ``fmt``; ConfigError (file, field, value) if it is not
    one: missing, unreadable, not JSON, truncated, another format or a newer version."""
    if not path.is_file():
        raise ConfigError("file not found", file=path)
    try:
        data = json.loads(path.read_bytes().decode("utf-8"))
    except json.JSONDecodeError as exc:
        raise ConfigError(f"not valid JSON at line {exc.lineno}, column {exc.colno}: {exc.msg}",
                          file=path) from None
    except (OSError, UnicodeDecodeError, RecursionError) as exc:
        raise ConfigError(f"cannot read: {type(exc).__name__}: {exc}", file=path) from None
    if not isinstance(data, dict):
        raise ConfigError("the top level must be a JSON object", file=path)
    if data.get("format") != fmt:
        raise ConfigError(f"not a {fmt} file", file=path, field="format",
                          value=data.get("format"), has_value=True)
    version = data.get("version")
    if not isinstance(version, int) or isinstance(version, bool) or version < 1:
        raise ConfigError("missing or bad format version", file=path, field="version",
                          value=version, has_value=True)
    if version > VERSION:
        raise ConfigError(f"written by a newer wbc (format version {version}); this wbc "
                          f"reads versions up to {VERSION}", file=path, field="version",
                          value=version)
    return data


def validated(model: type[M], data: Any, path: Path, field: str) -> M:
    """``data`` checked against ``model``; a ConfigError names ``field`` (a dotted
    prefix such as ``dmps.position``), the offending key under it and its value."""
    if not isinstance(data, dict):
        raise ConfigError("expected an object", file=path, field=field, value=data,
                          has_value=True)
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        err = validation_to_config_error(exc, path, data)
    shown = str(err).endswith(f"(got {err.value!r})")
    raise ConfigError(err.reason, file=path,
                      field=f"{field}.{err.field}" if err.field else field,
                      value=err.value, has_value=shown) from None


def dmp_from_data(data: Any, path: Path, field: str, force: bool = False) -> DMP:
    """A DMP entry of a model file (:class:`wbc.config.learning.DMPModel`), or ConfigError."""
    checked = validated(DMPModel, data, path, field)
    if force and checked.type != "force":
        raise ConfigError("expected a force DMP (type 'force')", file=path, field=f"{field}.type",
                          value=checked.type, has_value=True)
    try:
        dmp = DMP.from_dict(checked.model_dump())
    except (KeyError, TypeError, ValueError) as exc:  # what the schema cannot see
        raise ConfigError(str(exc), file=path, field=field) from None
    if force and not isinstance(dmp, ForceDMP):  # pragma: no cover - the schema checks
        raise ConfigError("expected a force DMP", file=path, field=f"{field}.type")
    return dmp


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


def _numbers(v: Any, path: Path, field: str, shape: tuple[int, ...] | None = None,
             positive: bool = False) -> Any:
    """``v`` as a finite float array (of ``shape``), or ConfigError naming ``field``."""
    want = "a positive number" if positive else (
        "a finite number" if shape == () else f"{shape[0] if shape else 'a list of'} "
        "finite numbers")
    if isinstance(v, bool) or (isinstance(v, list) and any(isinstance(x, bool) for x in v)):
        raise ConfigError(f"expected {want}, got a boolean", file=path, field=field, value=v,
                          has_value=True)
    try:
        a = np.asarray(v, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(f"expected {want}", file=path, field=field, value=v,
                          has_value=True) from None
    if (shape is not None and a.shape != shape) or not np.all(np.isfinite(a)) \
            or np.any(np.abs(a) > 1e15) or (positive and not np.all(a > 0.0)):
        raise ConfigError(f"expected {want}", file=path, field=field, value=v, has_value=True)
    return a


def task_from_dict(data: Any, path: Path, field: str, n_dims: int = 3) -> StageTask:
    """A :class:`StageTask` entry of a stage file (``start``/``goal`` of ``n_dims``)."""
    if not isinstance(data, dict):
        raise ConfigError("expected a task object", file=path, field=field)

    def arr(key: str, n: int, required: bool = False) -> Any:
        v = data.get(key)
        if v is None:
            if required:
                raise ConfigError("missing value", file=path, field=f"{field}.{key}")
            return None
        return _numbers(v, path, f"{field}.{key}", (n,))

    if data.get("duration") is None:
        raise ConfigError("expected a duration in seconds", file=path,
                          field=f"{field}.duration", value=None, has_value=True)
    duration = float(_numbers(data.get("duration"), path, f"{field}.duration", (),
                              positive=True))
    fs, fg = data.get("force_start"), data.get("force_goal")
    return StageTask(start=arr("start", n_dims, True), goal=arr("goal", n_dims, True),
                     duration=duration, start_orientation=arr("start_orientation", 4),
                     goal_orientation=arr("goal_orientation", 4),
                     orientation=arr("orientation", 4),
                     force_start=None if fs is None else float(
                         _numbers(fs, path, f"{field}.force_start", ())),
                     force_goal=None if fg is None else float(
                         _numbers(fg, path, f"{field}.force_goal", ())))


def quaternion_from_data(v: Any, path: Path, field: str) -> Any:
    """A unit quaternion entry (x, y, z, w) or None; ConfigError unless 4 finite numbers
    of norm within 1e-6 of 1."""
    if v is None:
        return None
    q = _numbers(v, path, field, (4,))
    if abs(float(np.linalg.norm(q)) - 1.0) > 1e-6:
        raise ConfigError("expected a unit quaternion (x, y, z, w)", file=path, field=field,
                          value=v, has_value=True)
    return q


def config_from_data(data: Any, path: Path, field: str = "config") -> LearnConfig:
    """The :class:`LearnConfig` stored in a model file; ConfigError naming the field."""
    return validated(LearnConfig, data or {}, path, field)


def fusion_from_data(data: Any, path: Path, field: str = "fusion") -> Fusion:
    """The GMR :class:`Fusion` stored in a model file; ConfigError naming the field."""
    checked = validated(FusionModel, data, path, field)
    try:
        return Fusion.from_dict(checked.model_dump())
    except (KeyError, TypeError, ValueError, np.linalg.LinAlgError) as exc:
        raise ConfigError(str(exc), file=path, field=field) from None
