"""Bad model and demonstration files (issue 16): a ConfigError naming file, field and
value, or a valid load; never a deep traceback, a 24 GB allocation or a NaN rollout."""

from __future__ import annotations

import json
import math
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from wbc.errors import ConfigError
from wbc.learning import (
    FusionConfig,
    LearnConfig,
    StagePrimitive,
    learn_carry,
    load_demo,
    load_dmp,
    load_stage,
    save_demo,
    save_dmp,
)

CFG = LearnConfig(fusion=FusionConfig(n_components=4))
FUZZ = settings(max_examples=60, deadline=3000, derandomize=True,
                suppress_health_check=[HealthCheck.function_scoped_fixture,
                                       HealthCheck.too_slow])


@pytest.fixture(scope="module")
def stage_text(demos4) -> str:
    return json.dumps(learn_carry(demos4, CFG).to_dict())


def _write(tmp_path: Path, data: Any, name: str = "m.json") -> Path:
    p = tmp_path / name
    p.write_text(data if isinstance(data, str) else json.dumps(data))
    return p


def _runs(stage: StagePrimitive) -> None:
    """A loaded stage must give finite targets (a valid load is a usable one)."""
    stage.reset()
    for _ in range(3):
        s = stage.step(0.01)
        assert np.all(np.isfinite(s.position)) and np.all(np.isfinite(s.velocity))
        assert s.force is None or math.isfinite(s.force)
    traj = stage.rollout(stage.duration / 20)
    assert np.all(np.isfinite(traj.position))


@pytest.mark.parametrize(("key", "value"), [("n_basis", 1e9), ("alpha_phase", 0.0),
                                            ("alpha_phase", -1.0), ("n_dims", 1e7),
                                            ("tau", 0.0), ("K", float("inf"))])
def test_huge_or_degenerate_dmp_parameters_are_refused_fast(tmp_path: Path, stage_text: str,
                                                           key: str, value: float) -> None:
    """Issue 16: ``n_basis: 1e9`` took 24 GB and was killed; ``alpha_phase: 0`` rolled
    out NaN.  Both are now refused before anything is allocated."""
    data = json.loads(stage_text)
    data["dmps"]["position"][key] = value
    p = _write(tmp_path, json.dumps(data).replace("Infinity", "1e999"))
    t0 = time.perf_counter()
    with pytest.raises(ConfigError) as info:
        load_stage(p)
    assert time.perf_counter() - t0 < 1.0
    assert info.value.field == f"dmps.position.{key}"
    assert "m.json" in str(info.value)
    if math.isfinite(value):
        assert info.value.value == value


def test_bad_mixture_and_task_entries_name_the_field(tmp_path: Path, stage_text: str) -> None:
    cases = [
        (("fusion", "n_out"), 1e9, "fusion.n_out"),
        (("fusion", "covariances"), "neg", "fusion"),
        (("learned_task", "duration"), -4.0, "learned_task.duration"),
        (("learned_task", "goal"), ["a", "b", "c"], "learned_task.goal"),
        (("carry_orientation",), [0.0, 0.0, 0.0, 0.0], "carry_orientation"),
        (("config", "n_basis"), True, "config.n_basis"),
    ]
    for keys, value, field in cases:
        data = json.loads(stage_text)
        node = data
        for k in keys[:-1]:
            node = node[k]
        if value == "neg":  # a covariance that is not positive definite
            value = [[[-abs(x) for x in row] for row in c] for c in node[keys[-1]]]
        node[keys[-1]] = value
        with pytest.raises(ConfigError) as info:
            load_stage(_write(tmp_path, data))
        assert info.value.field == field, (keys, str(info.value))


def test_dmp_file_round_trip_and_its_faults(tmp_path: Path, demos4) -> None:
    dmp = learn_carry(demos4, CFG).position
    p = save_dmp(dmp, tmp_path / "d.json")
    np.testing.assert_array_equal(load_dmp(p).rollout(0.05).y, dmp.rollout(0.05).y)
    data = json.loads(p.read_text())
    data["dmp"]["weights"] = data["dmp"]["weights"][:2]
    with pytest.raises(ConfigError) as info:
        load_dmp(_write(tmp_path, data))
    assert info.value.field == "dmp" and "weights" in str(info.value)


# ------------------------------------------------------------------ fuzzing
BAD = [float("nan"), float("inf"), -1.0, 0.0, 1e9, 1e300, "x", True, None, [], {}, [[1.0]],
       [1.0, 2.0]]


def _leaves(node: Any, path: tuple = ()) -> list[tuple]:
    if isinstance(node, dict):
        return [p for k, v in node.items() for p in _leaves(v, (*path, k))] + [path]
    if isinstance(node, list) and node:
        return [p for i, v in enumerate(node) for p in _leaves(v, (*path, i))] + [path]
    return [path]


def _load_or_refuse(p: Path) -> None:
    t0 = time.perf_counter()
    try:
        stage = load_stage(p)
    except ConfigError as exc:
        assert str(p.name) in str(exc)
    else:
        _runs(stage)
    assert time.perf_counter() - t0 < 2.0


@FUZZ
@given(data=st.data())
def test_fuzz_model_file_values(tmp_path: Path, stage_text: str, data) -> None:
    """Any leaf (or branch) of a stage file replaced by a bad value: NaN, inf, negative,
    huge, a string, a boolean, null, an empty or wrongly shaped list."""
    doc = json.loads(stage_text)
    leaves = [p for p in _leaves(doc) if p]
    path = data.draw(st.sampled_from(leaves))
    node = doc
    for k in path[:-1]:
        node = node[k]
    if data.draw(st.booleans()) and isinstance(node, dict):
        del node[path[-1]]
    else:
        node[path[-1]] = data.draw(st.sampled_from(BAD))
    _load_or_refuse(_write(tmp_path, json.dumps(doc, allow_nan=True)))


@FUZZ
@given(cut=st.floats(0.0, 1.0), flips=st.lists(st.tuples(st.floats(0.0, 1.0),
                                                          st.integers(0, 255)), max_size=8))
def test_fuzz_model_file_bytes(tmp_path: Path, stage_text: str, cut: float,
                               flips: list[tuple[float, int]]) -> None:
    """A stage file truncated anywhere (or emptied) and with random bytes written in."""
    raw = bytearray(stage_text.encode())
    raw = raw[:int(cut * len(raw))] if cut < 1.0 else raw
    for where, byte in flips:
        if raw:
            raw[min(int(where * len(raw)), len(raw) - 1)] = byte
    p = tmp_path / "m.json"
    p.write_bytes(bytes(raw))
    _load_or_refuse(p)


@pytest.fixture(scope="module")
def npz_bytes(demos4, tmp_path_factory) -> bytes:
    return save_demo(demos4[0], tmp_path_factory.mktemp("npz") / "d.npz").read_bytes()


def _load_demo_or_refuse(p: Path) -> None:
    t0 = time.perf_counter()
    try:
        d = load_demo(p)
    except ConfigError as exc:
        assert p.name in str(exc)
    else:
        assert np.all(np.isfinite(d.position)) and np.all(np.diff(d.t) > 0)
    assert time.perf_counter() - t0 < 2.0


@pytest.mark.parametrize("make", [
    lambda raw: b"",                              # empty
    lambda raw: raw[: len(raw) // 2],             # truncated
    lambda raw: raw[:40],                         # just the zip header
    lambda raw: bytes(range(256)) * 4,            # random bytes
    lambda raw: raw[:100] + b"\0" * 200 + raw[300:],  # a corrupt member
])
def test_corrupt_npz_demo_is_a_config_error(tmp_path: Path, npz_bytes: bytes, make) -> None:
    """Issue 16: a corrupt .npz gave BadZipFile or TypeError."""
    p = tmp_path / "d.npz"
    p.write_bytes(make(npz_bytes))
    with pytest.raises(ConfigError) as info:
        load_demo(p)
    assert "d.npz" in str(info.value)


@pytest.mark.parametrize(("arrays", "field"), [
    ({"t": np.arange(30) * 0.1, "position": np.zeros((30, 3), dtype=complex)},
     "array 'position'"),
    ({"t": np.arange(30) * 0.1, "position": np.zeros((30, 3), dtype=bool)}, "array 'position'"),
    ({"t": np.array(["a"] * 30), "position": np.zeros((30, 3))}, "array 't'"),
    ({"t": np.arange(30) * 0.1, "position": np.zeros((30, 3, 1))}, "array 'position'"),
])
def test_npz_of_wrong_dtype_or_shape(tmp_path: Path, arrays: dict, field: str) -> None:
    p = tmp_path / "d.npz"
    np.savez(p, **arrays)
    with pytest.raises(ConfigError) as info:
        load_demo(p)
    assert info.value.field == field


def test_csv_with_a_nul_byte(tmp_path: Path) -> None:
    p = tmp_path / "d.csv"
    p.write_text("t,x,y,z\n" + "\n".join(f"{0.1 * i},0,0,0" for i in range(30)) + "\n0.\0,1,2\n")
    with pytest.raises(ConfigError, match="d.csv"):
        load_demo(p)


@FUZZ
@given(cut=st.floats(0.0, 1.0), flips=st.lists(st.tuples(st.floats(0.0, 1.0),
                                                          st.integers(0, 255)), max_size=6),
       csv_file=st.booleans())
def test_fuzz_demo_files(tmp_path: Path, demos4, npz_bytes: bytes, cut: float,
                         flips: list[tuple[float, int]], csv_file: bool) -> None:
    """Demonstration files (.npz and .csv) truncated and overwritten with random bytes."""
    if csv_file:
        raw = bytearray(save_demo(demos4[1], tmp_path / "src.csv").read_bytes())
    else:
        raw = bytearray(npz_bytes)
    raw = raw[:int(cut * len(raw))] if cut < 1.0 else raw
    for where, byte in flips:
        if raw:
            raw[min(int(where * len(raw)), len(raw) - 1)] = byte
    p = tmp_path / ("d.csv" if csv_file else "d.npz")
    p.write_bytes(bytes(raw))
    _load_demo_or_refuse(p)
