"""Saving and loading learned models: a versioned JSON file.

Learning (teaching, GMR, fitting) and execution (the control loop) can then run at
different times and in different processes.  A stage file holds everything needed
to run it, and to show how it was learned::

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

from wbc.errors import ConfigError
from wbc.learning.dmp import DMP
from wbc.learning.force import ForceDMP
from wbc.learning.gmr_fusion import Fusion
from wbc.learning.stage import LearnConfig, StagePrimitive, StageTask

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


def _write_json(data: dict[str, Any], path: Path) -> Path:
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


def _read_json(path: Path, fmt: str) -> dict[str, Any]:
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


def _dmp_from(data: Any, path: Path, field: str, force: bool = False) -> DMP:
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


# -------------------------------------------------------------------------- DMPs
def save_dmp(dmp: DMP, path: str | Path) -> Path:
    """Write one DMP (or force DMP) to a versioned JSON file."""
    data = {"format": DMP_FORMAT, "version": VERSION, "wbc_version": _wbc_version(),
            "created": datetime.now(timezone.utc).isoformat(timespec="seconds"),
            "dmp": dmp.to_dict()}
    return _write_json(data, Path(path))


def load_dmp(path: str | Path) -> DMP:
    """Read a file written by :func:`save_dmp`."""
    path = Path(path)
    data = _read_json(path, DMP_FORMAT)
    return _dmp_from(data.get("dmp"), path, "dmp")


# ------------------------------------------------------------------------ stages
def _task_to_dict(task: StageTask) -> dict[str, Any]:
    def arr(v: Any) -> Any:
        return None if v is None else np.asarray(v, dtype=float).tolist()

    return {"start": arr(task.start), "goal": arr(task.goal), "duration": task.duration,
            "start_orientation": arr(task.start_orientation),
            "goal_orientation": arr(task.goal_orientation),
            "orientation": arr(task.orientation), "force_start": task.force_start,
            "force_goal": task.force_goal}


def _task_from_dict(data: Any, path: Path, field: str) -> StageTask:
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


def stage_to_dict(stage: StagePrimitive) -> dict[str, Any]:
    """The JSON-able form of a stage (see the module docstring)."""
    task = stage.task
    ori = None
    if stage.orientation is not None:
        ori = {"start": task.start_orientation.tolist(),  # type: ignore[union-attr]
               "goal": task.goal_orientation.tolist()}  # type: ignore[union-attr]
    return {
        "format": STAGE_FORMAT, "version": VERSION, "wbc_version": _wbc_version(),
        "created": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "kind": stage.kind, "duration": stage.duration,
        "dmps": {"position": stage.position.to_dict(),
                 "orientation": None if stage.orientation is None else stage.orientation.to_dict(),
                 "force": None if stage.force is None else stage.force.to_dict()},
        "orientation": ori,
        "carry_orientation": None if task.orientation is None else task.orientation.tolist(),
        "chart_reference": (None if stage.chart_reference is None
                            else stage.chart_reference.tolist()),
        "task": _task_to_dict(task),
        "learned_task": _task_to_dict(stage.learned_task),
        "config": stage.config.model_dump(mode="json"),
        "fusion": None if stage.fusion is None else stage.fusion.to_dict(),
    }


def stage_from_dict(data: dict[str, Any], path: str | Path = "<dict>") -> StagePrimitive:
    """Rebuild a stage from :func:`stage_to_dict`'s output; ConfigError on bad data."""
    path = Path(path)
    kind = data.get("kind")
    if kind not in ("move", "carry"):
        raise ConfigError("expected 'move' or 'carry'", file=path, field="kind", value=kind,
                          has_value=True)
    dmps = data.get("dmps")
    if not isinstance(dmps, dict):
        raise ConfigError("missing the DMPs", file=path, field="dmps")
    position = _dmp_from(dmps.get("position"), path, "dmps.position")
    orientation = (None if dmps.get("orientation") is None
                   else _dmp_from(dmps["orientation"], path, "dmps.orientation"))
    force = (None if dmps.get("force") is None
             else _dmp_from(dmps["force"], path, "dmps.force", force=True))
    try:
        config = LearnConfig.model_validate(data.get("config") or {})
    except ValidationError as exc:
        err = exc.errors()[0]
        loc = ".".join(str(p) for p in err.get("loc", ()))
        raise ConfigError(err.get("msg", "invalid"), file=path, field=f"config.{loc}",
                          value=err.get("input"), has_value=True) from None
    fusion = None
    if data.get("fusion") is not None:
        try:
            fusion = Fusion.from_dict(data["fusion"])
        except KeyError as exc:
            raise ConfigError("missing key", file=path,
                              field=f"fusion.{exc.args[0]}") from None
        except (TypeError, ValueError, np.linalg.LinAlgError) as exc:
            raise ConfigError(str(exc), file=path, field="fusion") from None
    ori = data.get("orientation")
    if orientation is not None and not isinstance(ori, dict):
        raise ConfigError("a move stage with an orientation DMP needs start and goal",
                          file=path, field="orientation")
    try:
        stage = StagePrimitive(
            kind, position, orientation=orientation, force=force,  # type: ignore[arg-type]
            start_orientation=None if orientation is None else ori["start"],  # type: ignore
            goal_orientation=None if orientation is None else ori["goal"],  # type: ignore
            carry_orientation=data.get("carry_orientation"), fusion=fusion,
            chart_reference=data.get("chart_reference"), config=config)
    except (KeyError, TypeError, ValueError) as exc:
        raise ConfigError(f"inconsistent stage: {exc}", file=path) from None
    if data.get("learned_task") is not None:
        stage.learned_task = _task_from_dict(data["learned_task"], path, "learned_task")
    return stage


def save_stage(stage: StagePrimitive, path: str | Path) -> Path:
    """Write a learned stage primitive to ``path`` (JSON, versioned, written atomically)."""
    return _write_json(stage_to_dict(stage), Path(path))


def load_stage(path: str | Path) -> StagePrimitive:
    """Read a stage written by :func:`save_stage`, ready to :meth:`~StagePrimitive.step`."""
    path = Path(path)
    return stage_from_dict(_read_json(path, STAGE_FORMAT), path)
