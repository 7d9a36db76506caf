"""A sweep's results folder: ``runs.jsonl`` (one row per finished run),
``sweep.json`` (what was swept) and ``variants/v<i>.yaml`` (each variant's
scenario, to re-run any row with ``wbc experiment``).

A row is one JSON object on one line, appended and ``fsync``-ed as its run
finishes: ``key`` (``experiment|v<variant>|p<partner>``), ``experiment``,
``variant`` (index), ``variant_values`` (field path -> value), ``partner``
(seed), every metric of :func:`wbc.transport.experiments.metrics` at the top
level (SI units), ``seconds`` (the run's wall time), ``node`` (where it ran);
or ``error`` (a message) for a run that raised.  A killed sweep leaves at most
one partial last line, which :func:`read_rows` skips.  JSONL rather than
Parquet: Ray's wheel does not bring pyarrow, and JSONL appends row by row.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import yaml

from wbc.config.sweep import Sweep
from wbc.errors import WbcError
from wbc.outdir import write_json, write_text

ROWS = "runs.jsonl"
SPEC = "sweep.json"


def run_key(experiment: str, variant: int, partner: int) -> str:
    return f"{experiment}|v{variant}|p{partner}"


def read_rows(folder: str | Path) -> list[dict]:
    """The rows of ``folder/runs.jsonl`` (none if absent), the last per key
    (a resumed run replaces an earlier failed one); a torn last line (the
    sweep was killed while writing it) is skipped."""
    path = Path(folder) / ROWS
    if not path.is_file():
        return []
    rows: dict[str, dict] = {}
    lines = path.read_text(encoding="utf-8").splitlines()
    for n, line in enumerate(lines):
        if not line.strip():
            continue
        try:
            row = json.loads(line)
        except json.JSONDecodeError:
            if n == len(lines) - 1:
                continue                  # the line being written when it was killed
            raise WbcError(f"{path}: line {n + 1} is not a JSON row; it was not written by "
                           "wbc sweep (remove the folder or use another --out)") from None
        if not isinstance(row, dict) or "key" not in row:
            raise WbcError(f"{path}: line {n + 1} is not a sweep row (no 'key')")
        rows[row["key"]] = row
    return list(rows.values())


class RowWriter:
    """Appends rows to ``runs.jsonl``, each flushed and fsync-ed at once."""

    def __init__(self, folder: str | Path) -> None:
        path = Path(folder) / ROWS
        # a torn last line (a killed sweep) is cut off: the next row starts a line
        if path.is_file() and path.stat().st_size:
            data = path.read_bytes()
            if not data.endswith(b"\n"):
                with open(path, "r+b") as f:
                    f.truncate(data.rfind(b"\n") + 1)
        self.file = open(path, "a", encoding="utf-8")  # noqa: SIM115 - closed by close()

    def write(self, row: dict) -> None:
        self.file.write(json.dumps(row) + "\n")
        self.file.flush()
        os.fsync(self.file.fileno())

    def close(self) -> None:
        self.file.close()


def spec_of(sweep: Sweep) -> dict:
    """``sweep.json``'s content: the sweep as configured and its fingerprint."""
    return {"name": sweep.config.name, "file": str(sweep.file) if sweep.file else None,
            "scenario": str(sweep.base), "config": sweep.config.model_dump(mode="json"),
            "fingerprint": sweep.fingerprint(),
            "variants": [{"index": v.index, "values": v.values} for v in sweep.variants]}


def done_keys(sweep: Sweep, rows: list[dict]) -> set[str]:
    """The keys of the runs already finished (no ``error``) with the variant
    values this sweep gives them."""
    values = {v.index: json.loads(json.dumps(v.values)) for v in sweep.variants}
    return {r["key"] for r in rows if "error" not in r
            and values.get(r.get("variant")) == r.get("variant_values")}


def check_resume(folder: Path, sweep: Sweep) -> None:
    """Refuse to resume into ``folder`` a sweep whose base scenario or
    perception differs from the one that wrote it."""
    path = folder / SPEC
    if not path.is_file():
        if (folder / ROWS).is_file():
            raise WbcError(f"{folder}: has {ROWS} but no {SPEC}: not a wbc sweep folder")
        return
    try:
        old = json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError:
        raise WbcError(f"{path}: not readable JSON; use --force to start the sweep "
                       "over") from None
    if old.get("fingerprint") != sweep.fingerprint():
        raise WbcError(f"--resume: {folder} holds a sweep of another base scenario or "
                       "perception setting; give another --out, or --force to start over")


def write_spec(folder: Path, sweep: Sweep) -> None:
    """``sweep.json`` and ``variants/v<i>.yaml`` (each variant's whole
    scenario, its robot file by absolute path: ``wbc experiment NAME
    --scenario variants/v3.yaml --seed S`` re-runs a row)."""
    write_json(folder / SPEC, spec_of(sweep))
    vdir = folder / "variants"
    vdir.mkdir(exist_ok=True)
    for v in sweep.variants:
        write_text(vdir / f"v{v.index}.yaml", variant_yaml(sweep, v.index))


def variant_yaml(sweep: Sweep, index: int) -> str:
    v = sweep.variants[index]
    head = (f"# wbc sweep {sweep.config.name}: variant {index} of {sweep.base}\n"
            + "".join(f"#   {k} = {json.dumps(x)}\n" for k, x in v.values.items()))
    return head + yaml.safe_dump(v.scenario, sort_keys=False)


def metric_row(experiment: str, variant: int, values: dict[str, Any], partner: int,
               metrics: dict | None = None, error: str | None = None, **extra: Any) -> dict:
    """One row (see the module docstring)."""
    row: dict[str, Any] = {"key": run_key(experiment, variant, partner),
                           "experiment": experiment, "variant": variant,
                           "variant_values": values, "partner": partner}
    if error is not None:
        row["error"] = error
    else:
        row.update(metrics or {})
    row.update(extra)
    return row
