"""Fuzzing the scenario and perception files (issue 16): bad numbers, broken files.

Every numeric field of a scenario (every field filled in, optional ones
included) and of the perception config is set to NaN, inf, a negative, a
huge or a tiny number, or a value of the wrong type; files are truncated,
corrupted or emptied.  Each case ends in a :class:`ConfigError` naming the
file, a field that is in the file and the value that stands there, or in a
valid load: a scenario whose world builds and steps with finite states, a
perception config whose pipeline builds against the robot.  Never another
exception, never a hang (under 10 s of CPU per case; a true hang, such as a
YAML alias bomb's, is guarded in a child process in test_loader.py).  Bounded numbers of
examples keep it fast.
"""

from __future__ import annotations

import copy
import json
import math
import re
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.conftest import ROOT
from wbc.config.loader import load_yaml
from wbc.config.perception import load_perception_config
from wbc.config.scenario import load_scenario
from wbc.errors import ConfigError

#: the same examples every run (a CI run is reproducible); each case's time is
#: checked as CPU time (:func:`within_10_s`), which another job on the machine
#: does not stretch as it stretches wall time
FUZZ = settings(deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


@contextmanager
def within_10_s() -> Iterator[None]:
    """The case took less than 10 s of this process's CPU time (also when it raised)."""
    t0 = time.process_time()
    try:
        yield
    finally:
        spent = time.process_time() - t0
        assert spent < 10.0, f"a case took {spent:.1f} s of CPU"


def _full_scenario() -> dict[str, Any]:
    """The default scenario with every field written out, optional ones filled."""
    d = json.loads(load_scenario(ROOT / "scenarios" / "default.yaml").model_dump_json())
    d["robot"]["description"] = str(ROOT / "robots" / "baxter.yaml")
    d["ft_sensor"].update(force_bias=[0.1, -0.2, 0.3], torque_bias=[0.01, 0.0, -0.01],
                          dropouts=[[1.0, 1.5]])
    d["camera"]["dropouts"] = [[2.0, 2.2]]
    d["carry"]["waypoints"] = [[0.0, 0.1, 0.1]]
    d["partner"]["interference"] = [{"start": 2.0, "delta": 3.0, "rise": 0.5, "hold": 1.0}]
    d["partner"]["params"] = {"pace": 1.1, "stiffness_u": 600.0}
    d["robot"]["servo"].update(kp={"right_e1": 500.0}, kd={"right_e1": 30.0},
                               armature={"right_e1": 0.05})
    return d


def _full_perception() -> dict[str, Any]:
    d = load_perception_config(ROOT / "tasks" / "perception.yaml").model_dump(mode="json")
    d["cloud"].update(z_min=0.5, z_max=4.0)
    d["static"] = [{"name": "table", "frame": "world", "center": [1.0, 0.0, -0.5],
                    "rpy": [0.0, 0.0, 0.3], "half_extents": [0.4, 0.4, 0.02]}]
    return d


SCENARIO = _full_scenario()
PERCEPTION = _full_perception()


def numeric_leaves(d: Any, path: tuple = ()) -> list[tuple]:
    """The paths (keys and indices) of every number in ``d``."""
    if isinstance(d, dict):
        return [p for k, v in d.items() for p in numeric_leaves(v, path + (k,))]
    if isinstance(d, list):
        return [p for i, v in enumerate(d) for p in numeric_leaves(v, path + (i,))]
    return [path] if isinstance(d, (int, float)) and not isinstance(d, bool) else []


def with_value(d: dict, path: tuple, value: Any) -> dict:
    out = copy.deepcopy(d)
    cur = out
    for p in path[:-1]:
        cur = cur[p]
    cur[path[-1]] = value
    return out


def at(d: Any, field: str) -> Any:
    """What stands at the dotted ``field`` (``a.b[2].c``) of ``d``; KeyError if nothing."""
    for part in re.findall(r"[^.\[\]]+", field):
        if isinstance(d, list) and part.isdigit() and int(part) < len(d):
            d = d[int(part)]
        elif isinstance(d, dict) and part in d:
            d = d[part]
        else:
            raise KeyError(f"{field!r} is not in the file (at {part!r})")
    return d


def same(a: Any, b: Any) -> bool:
    """Equal, tuples as lists, NaN equal to NaN, an integer equal to the float
    nearest to it (2**53 + 1 written for a float field loads as 2**53)."""
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    if isinstance(a, bool) or isinstance(b, bool):     # True is not 1 here
        return type(a) is type(b) and a == b
    if isinstance(a, float) != isinstance(b, float) and all(
            isinstance(x, (int, float)) for x in (a, b)):
        return float(a) == float(b)          # an integer read into a float field rounds
    return a == b


def assert_names_file_field_value(err: ConfigError, path: Path, data: dict) -> None:
    """The error says which file, a field that is in it, and the value there."""
    assert err.file == str(path), err
    assert err.field, f"no field named: {err}"
    assert same(err.value, at(data, err.field)), (err, at(data, err.field))
    assert str(path) in str(err) and err.field in str(err)


def finite_numbers(d: Any) -> bool:
    if isinstance(d, dict):
        return all(finite_numbers(v) for v in d.values())
    if isinstance(d, (list, tuple)):
        return all(finite_numbers(v) for v in d)
    return not isinstance(d, float) or math.isfinite(d)


def assert_loaded_as_written(dumped: dict, path: tuple, value: Any) -> None:
    """A load keeps the value as written (no silent clamping or coercion) and
    holds only finite numbers."""
    got = dumped
    for p in path:
        got = got[p]
    assert same(got, value), f"{path}: {value!r} loaded as {got!r}"
    assert finite_numbers(dumped)


BAD_NUMBERS = st.one_of(
    st.sampled_from([math.nan, math.inf, -math.inf, -1, -1.0, 0, 0.0, 1e-300, 1e-9, 1e9, 1e300,
                     -1e300, 2 ** 63, "abc", "", True, False, None, [1.0], {"a": 1}]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-2 ** 70, max_value=2 ** 70))


@pytest.fixture(scope="module")
def case(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("fuzz") / "case.yaml"


# --------------------------------------------------------------------- scenarios
SCENARIO_LEAVES = numeric_leaves(SCENARIO)


def test_the_fuzzed_scenario_covers_every_section():
    sections = {p[0] for p in SCENARIO_LEAVES}
    assert sections >= {"duration", "seed", "floor_z", "robot", "box", "partner", "carry",
                        "obstacles", "camera", "ft_sensor", "physics"}
    assert len(SCENARIO_LEAVES) > 140


@settings(FUZZ, max_examples=40)
@given(path=st.sampled_from(SCENARIO_LEAVES), value=BAD_NUMBERS)
def test_a_bad_number_in_a_scenario_is_named_or_loads(case, path, value):
    data = with_value(SCENARIO, path, value)
    case.write_text(yaml.safe_dump(data))
    try:
        with within_10_s():
            sc = load_scenario(case)
    except ConfigError as err:
        assert_names_file_field_value(err, case, data)
        return
    assert_loaded_as_written(sc.model_dump(), path, value)


@settings(FUZZ, max_examples=6)
@given(path=st.sampled_from(SCENARIO_LEAVES),
       value=st.sampled_from([-1.0, 0.0, 1e-300, 1e-6, 1e3, 1e9, 1e300, -1e300]))
def test_a_scenario_that_loads_builds_a_world_that_steps(case, path, value):
    """A scenario builds (``wbc check``'s path) and steps to finite states, or
    the load or the build names the field."""
    from wbc.world.world import World

    data = with_value(SCENARIO, path, value)
    case.write_text(yaml.safe_dump(data))
    try:
        with within_10_s():
            world = World(case, camera=False)   # what wbc check builds, and a run
    except ConfigError as err:
        assert_names_file_field_value(err, case, data)
        return
    try:
        with within_10_s():
            world.robot.clock.sleep_until(0.1)
        js, ft = world.robot.joint_state(), world.robot.wrench()
        assert np.all(np.isfinite(world.data.qpos)) and np.all(np.isfinite(js.q))
        assert ft is None or np.all(np.isfinite(ft.force))
    finally:
        world.close()


# -------------------------------------------------------------------- perception
PERCEPTION_LEAVES = numeric_leaves(PERCEPTION)


@settings(FUZZ, max_examples=20)
@given(path=st.sampled_from(PERCEPTION_LEAVES), value=BAD_NUMBERS)
def test_a_bad_number_in_a_perception_config_is_named_or_builds(case, baxter_model, path,
                                                                  value):
    from wbc.perception.pipeline import load_perception

    data = with_value(PERCEPTION, path, value)
    case.write_text(yaml.safe_dump(data))
    try:
        with within_10_s():
            perception = load_perception(case, baxter_model)
    except ConfigError as err:
        assert_names_file_field_value(err, case, data)
        return
    assert_loaded_as_written(perception.config.model_dump(), path, value)


@pytest.fixture(scope="module")
def baxter_model():
    from wbc.robot import load_robot

    return load_robot(ROOT / "robots" / "baxter.yaml")


# ---------------------------------------------------------- broken files, any kind
SHIPPED = [ROOT / "scenarios" / "default.yaml", ROOT / "tasks" / "perception.yaml"]


def _load_as_kind(path: Path, kind: Path) -> None:
    if kind.parent.name == "scenarios":
        load_scenario(path)
    else:
        load_perception_config(path)


@settings(FUZZ, max_examples=20)
@given(kind=st.sampled_from(SHIPPED), cut=st.floats(0.0, 1.0))
def test_a_truncated_file_is_refused_or_loads(case, kind, cut):
    raw = kind.read_bytes().replace(b"../robots", str(ROOT / "robots").encode())
    case.write_bytes(raw[:int(cut * len(raw))])
    try:
        with within_10_s():
            _load_as_kind(case, kind)
    except ConfigError as err:
        assert err.file == str(case) and str(case) in str(err)


@settings(FUZZ, max_examples=20)
@given(kind=st.sampled_from(SHIPPED), where=st.lists(st.floats(0.0, 1.0), min_size=1,
                                                     max_size=8),
       junk=st.binary(min_size=1, max_size=8))
def test_a_corrupted_file_is_refused_or_loads(case, kind, where, junk):
    raw = bytearray(kind.read_bytes().replace(b"../robots", str(ROOT / "robots").encode()))
    for i, w in enumerate(where):
        raw[min(int(w * len(raw)), len(raw) - 1)] = junk[i % len(junk)]
    case.write_bytes(bytes(raw))
    try:
        with within_10_s():
            _load_as_kind(case, kind)
    except ConfigError as err:
        assert err.file == str(case) and str(case) in str(err)


@pytest.mark.parametrize("content, words", [
    (b"", "top level must be a mapping"),
    (b"   \n# only a comment\n", "top level must be a mapping"),
    (b"\x00\x01\x02 binary", "not valid YAML"),
    (b"\xff\xfe\xfa not UTF-8", "not a text file"),
    (b"box: [1, 2\n", "not valid YAML"),
    (b"- 1\n- 2\n", "not a list of 2"),
    (b"[" * 600 + b"]" * 600, "nested more than"),   # composing it passes the recursion limit
    (b"a: " + b"[" * 100 + b"]" * 100, "nested more than"),
])
def test_an_empty_or_broken_file_is_a_config_error(tmp_path, content, words):
    f = tmp_path / "broken.yaml"
    f.write_bytes(content)
    for load in (load_yaml, load_scenario, load_perception_config):
        with pytest.raises(ConfigError, match=words) as e:
            load(f)
        assert e.value.file == str(f)
