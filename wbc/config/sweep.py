"""Schema of a sweep YAML (``sweeps/*.yaml``, ``wbc sweep``; docs/sweep.md).

A sweep runs experiments x partners x scenario variants::

    name: mass-and-pace
    scenario: ../scenarios/default.yaml      # the base world (default: the built-in default)
    experiments: [force-control, generalize]
    partners: 1-64                           # seeds: "1-64", "1,3,7-9" or a list
    variants:                                # scenario fields by dotted path
      box.mass: [0.8, 1.0, 1.5]              # a list of values ...
      box.friction: {start: 0.4, stop: 0.8, num: 3}     # ... or a range (num or step)
      partner.params.pace: [0.85, 1.2]
      obstacles[0].path[2].t: [3.5, 4.0]     # the forearm's speed: when it arrives
    combine: grid                            # every combination (or zip: the i-th of each)

Every variant field is checked against the scenario schema
(:class:`wbc.config.scenario.Scenario`) and every combination is validated as a
whole scenario before anything runs; an error names the sweep file, the field
(``variants.box.mass[2]``) and the value.  Units are the scenario's (SI).
"""

from __future__ import annotations

import copy
import itertools
import json
import math
import re
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, Field, ValidationError, field_validator, model_validator

from wbc.config.base import Strict
from wbc.config.loader import load_model, validation_to_config_error
from wbc.config.scenario import Scenario, default_scenario_path, load_scenario, scenario_from_dict
from wbc.errors import ConfigError

EXPERIMENT_NAMES = Literal["position-only", "force-control", "interference", "generalize",
                           "obstacle"]
#: a sweep larger than this is refused (a typo in a range, not a plan)
MAX_RUNS = 1_000_000
_PATH = re.compile(r"[A-Za-z_]\w*(\[\d+\])*(\.[A-Za-z_]\w*(\[\d+\])*)*")
_TOKEN = re.compile(r"([A-Za-z_]\w*)|\[(\d+)\]")


def parse_partners(spec: str) -> list[int]:
    """``"1-16"`` or ``"1,3,7-9"`` -> partner seeds, each once, in order;
    a ValueError names the bad part."""
    seeds: list[int] = []
    for part in str(spec).split(","):
        m = re.fullmatch(r"\s*(\d+)\s*(?:-\s*(\d+)\s*)?", part)
        if not m or (m.group(2) is not None and int(m.group(2)) < int(m.group(1))):
            raise ValueError(f"bad partner list {spec!r} at {part!r}: give seeds and ranges "
                             "like 1-16 or 1,3,7-9")
        a = int(m.group(1))
        b = int(m.group(2)) if m.group(2) is not None else a
        seeds += [s for s in range(a, b + 1) if s not in seeds]
    return seeds


class Range(Strict):
    """Values from ``start`` to ``stop`` (both included): ``num`` evenly spaced
    ones, or every ``step`` (the last one <= ``stop``)."""

    start: float
    stop: float
    num: int | None = Field(None, ge=1, le=100_000)
    step: float | None = Field(None, gt=0.0)

    @model_validator(mode="after")
    def _one(self) -> Range:
        if (self.num is None) == (self.step is None):
            raise ValueError("give exactly one of 'num' (how many values) and 'step'")
        if self.step is not None and self.stop < self.start:
            raise ValueError(f"with 'step', stop ({self.stop}) must be >= start ({self.start})")
        if self.step is not None and (self.stop - self.start) / self.step > 100_000:
            raise ValueError(f"step {self.step} gives more than 100000 values")
        return self

    def values(self) -> list[float]:
        if self.num is not None:
            if self.num == 1:
                return [self.start]
            d = (self.stop - self.start) / (self.num - 1)
            return [self.start + i * d for i in range(self.num - 1)] + [self.stop]
        n = int(math.floor((self.stop - self.start) / self.step + 1e-9))
        return [self.start + i * self.step for i in range(n + 1)]


class SweepConfig(Strict):
    """A sweep: see the module docstring.  ``scenario``: the base scenario
    file, relative to the sweep file (default: ``scenarios/default.yaml``);
    ``perception``: obstacles from the depth camera (``wbc experiment
    --perception``)."""

    name: str = Field("sweep", min_length=1)
    description: str = ""
    scenario: str | None = None
    experiments: list[EXPERIMENT_NAMES] = Field(min_length=1)
    partners: list[int] | str = "1-4"
    perception: bool = False
    combine: Literal["grid", "zip"] = "grid"
    #: field path -> a list of values, or a :class:`Range` (checked by :func:`load_sweep`,
    #: which names the field and the value of a bad one)
    variants: dict[str, Any] = Field(default_factory=dict)

    @field_validator("experiments")
    @classmethod
    def _unique(cls, v: list[str]) -> list[str]:
        dup = sorted({e for e in v if v.count(e) > 1})
        if dup:
            raise ValueError(f"experiments repeated: {dup}")
        return v

    @field_validator("partners")
    @classmethod
    def _partners(cls, v: list[int] | str) -> list[int]:
        seeds = parse_partners(v) if isinstance(v, str) else list(v)
        if not seeds:
            raise ValueError("no partner seeds: give at least one, e.g. 1-64")
        bad = [s for s in seeds if s < 0]
        if bad:
            raise ValueError(f"partner seeds must be >= 0, got {bad}")
        if len(set(seeds)) != len(seeds):
            raise ValueError("partner seeds repeated")
        return seeds

    def value_lists(self, file: str | Path | None = None) -> dict[str, list[Any]]:
        """Each variant field's values (a range expanded); a ConfigError names
        the file, the field (``variants.box.mass``) and the value."""
        out: dict[str, list[Any]] = {}
        for key, vals in self.variants.items():
            where = f"variants.{key}"
            if not _PATH.fullmatch(key):
                raise ConfigError("not a field path like box.mass, partner.params.pace or "
                                  "obstacles[0].path[2].t", file=file, field="variants",
                                  value=key)
            if isinstance(vals, list):
                if not vals:
                    raise ConfigError("an empty list of values", file=file, field=where)
                out[key] = vals
            elif isinstance(vals, dict):
                try:
                    out[key] = Range.model_validate(vals).values()
                except ValidationError as exc:
                    e = validation_to_config_error(exc, file, vals)
                    raise ConfigError(f"a range {{start, stop, num | step}}: {e.reason}",
                                      file=file, field=where + (f".{e.field}" if e.field
                                                                else ""),
                                      value=e.value if e.field else vals) from None
            else:
                raise ConfigError("expected a list of values or a range {start, stop, num} / "
                                  "{start, stop, step}", file=file, field=where, value=vals)
        return out


# ------------------------------------------------------------------ field paths
def _tokens(path: str) -> list[str | int]:
    return [m.group(1) if m.group(1) is not None else int(m.group(2))
            for m in _TOKEN.finditer(path)]


def _model_in(annotation: Any) -> type[BaseModel] | None:
    """The pydantic model inside ``annotation`` (itself, an optional, a list's
    item, a union member), or None."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    for a in typing.get_args(annotation):
        m = _model_in(a)
        if m is not None:
            return m
    return None


def _is_mapping(annotation: Any) -> bool:
    if typing.get_origin(annotation) is dict:
        return True
    return any(_is_mapping(a) for a in typing.get_args(annotation))


def check_path(path: str, data: dict, model: type[BaseModel]) -> None:
    """Raise a ValueError unless ``path`` names a field of ``model`` (whose
    dumped data is ``data``): model fields by name, list items by an index that
    exists in ``data``, any key of a mapping field (``partner.params.pace``)."""
    cur: Any = data
    where = ""
    free = False                   # inside a mapping field: any key
    for tok in _tokens(path):
        if isinstance(tok, int):
            if not isinstance(cur, list):
                raise ValueError(f"{where or path} is not a list: no [{tok}]")
            if tok >= len(cur):
                raise ValueError(f"{where}[{tok}]: the base scenario has {len(cur)} item(s) "
                                 f"in {where}")
            cur = cur[tok]
            where += f"[{tok}]"
            continue
        if model is not None and not free:
            f = model.model_fields.get(tok)
            if f is None or f.exclude:
                known = ", ".join(k for k, v in model.model_fields.items() if not v.exclude)
                raise ValueError(f"{(where + '.' if where else '') + tok}: no such scenario "
                                 f"field (known here: {known})")
            free = _is_mapping(f.annotation) and _model_in(f.annotation) is None
            model = _model_in(f.annotation)
        elif not free:
            raise ValueError(f"{where}: a value, it has no field {tok!r}")
        else:
            free = False
        where += ("." if where else "") + tok
        cur = cur.get(tok) if isinstance(cur, dict) else None


def set_path(data: dict, path: str, value: Any) -> None:
    """Set ``path`` (see :func:`check_path`) to ``value`` in ``data``, in place."""
    toks = _tokens(path)
    cur: Any = data
    for tok in toks[:-1]:
        if isinstance(tok, str) and (tok not in cur or cur[tok] is None):
            cur[tok] = {}
        cur = cur[tok]
    cur[toks[-1]] = value


# ----------------------------------------------------------------------- sweeps
@dataclass
class Variant:
    """One scenario variant: its index, the values it sets (field path ->
    value) and the whole scenario as data (``Scenario.model_dump``)."""

    index: int
    values: dict[str, Any]
    scenario: dict


@dataclass
class Sweep:
    """A loaded sweep: its config, file, base scenario file and variants;
    :meth:`runs` lists every run as (experiment, variant index, partner seed)."""

    config: SweepConfig
    file: Path | None
    base: Path
    base_data: dict
    variants: list[Variant] = field(default_factory=list)

    def runs(self) -> list[tuple[str, int, int]]:
        """Partner by partner within a variant, every experiment for each: a
        sweep stopped half-way has every experiment over its first partners."""
        return [(e, v.index, s) for v in self.variants for s in self.config.partners
                for e in self.config.experiments]

    def fingerprint(self) -> dict:
        """What a resumed sweep must share with the one it continues: the base
        scenario (every field) and the perception flag."""
        return {"base_scenario": json.loads(json.dumps(self.base_data)),
                "perception": self.config.perception}


def _base_data(base: Path) -> dict:
    sc = load_scenario(base)
    data = sc.model_dump(mode="json")
    data["robot"]["description"] = str(sc.robot_path())
    return data


def _combinations(cfg: SweepConfig, value_lists: dict[str, list[Any]], file: Path | None
                  ) -> list[dict[str, Any]]:
    keys = list(value_lists)
    lists = list(value_lists.values())
    if not keys:
        return [{}]
    if cfg.combine == "zip":
        n = {len(v) for v in lists}
        if len(n) > 1:
            raise ConfigError("combine: zip needs the same number of values in every variant "
                              f"field (got {dict(zip(keys, map(len, lists), strict=True))})",
                              file=file, field="variants")
        return [dict(zip(keys, vals, strict=True)) for vals in zip(*lists, strict=True)]
    total = math.prod(len(v) for v in lists)
    if total * len(cfg.experiments) * len(cfg.partners) > MAX_RUNS:
        raise ConfigError(f"{total} variants x {len(cfg.experiments)} experiments x "
                          f"{len(cfg.partners)} partners is more than {MAX_RUNS} runs",
                          file=file, field="variants")
    return [dict(zip(keys, vals, strict=True)) for vals in itertools.product(*lists)]


def _variant_error(exc: ConfigError, values: dict[str, Any], lists: dict[str, list],
                   file: Path | None, index: int) -> ConfigError:
    """A scenario's ConfigError for variant ``index`` told as the sweep file's."""
    bad = exc.field or ""
    for key, value in values.items():
        if bad == key or bad.startswith(key + ".") or bad.startswith(key + "[") \
                or key.startswith(bad + ".") or key.startswith(bad + "["):
            i = next(i for i, v in enumerate(lists[key]) if v == value)
            return ConfigError(f"{exc.reason} (scenario field '{bad}')", file=file,
                               field=f"variants.{key}[{i}]", value=value)
    return ConfigError(f"variant {index} ({_show(values)}) makes an invalid scenario: "
                       f"{exc}", file=file, field="variants")


def _show(values: dict[str, Any]) -> str:
    return ", ".join(f"{k}={json.dumps(v)}" for k, v in values.items()) or "the base scenario"


def load_sweep(path: str | Path) -> Sweep:
    """Read a sweep YAML, check its variant fields against the scenario schema
    and validate every variant's scenario; see the module docstring."""
    path = Path(path)
    cfg = load_model(SweepConfig, path)
    base = default_scenario_path() if cfg.scenario is None else Path(cfg.scenario)
    if not base.is_absolute():
        base = (path.resolve().parent / base).resolve()
    if not base.is_file():
        raise ConfigError("scenario file not found", file=path, field="scenario",
                          value=cfg.scenario)
    data = _base_data(base)
    lists = cfg.value_lists(path)
    for key in lists:
        try:
            check_path(key, data, Scenario)
        except ValueError as exc:
            raise ConfigError(str(exc), file=path, field=f"variants.{key}") from None
    sweep = Sweep(cfg, path, base, data)
    for i, values in enumerate(_combinations(cfg, lists, path)):
        d = copy.deepcopy(data)
        for key, value in values.items():
            set_path(d, key, value)
        try:
            sc = scenario_from_dict(d, source=base)
        except ConfigError as exc:
            raise _variant_error(exc, values, lists, path, i) from None
        d = sc.model_dump(mode="json")
        sweep.variants.append(Variant(i, values, d))
    return sweep
