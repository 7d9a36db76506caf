"""Scenario files: the shipped ones load; bad ones say file, field and value."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
import yaml

from wbc.errors import ConfigError
from wbc.world.scenario import Scenario, load_scenario

ROOT = Path(__file__).resolve().parents[2]


def write(tmp_path: Path, data: dict, name: str = "bad.yaml") -> Path:
    p = tmp_path / name
    p.write_text(yaml.safe_dump(data))
    return p


@pytest.fixture()
def base() -> dict:
    d = yaml.safe_load((ROOT / "scenarios" / "default.yaml").read_text())
    d["robot"]["description"] = str(ROOT / "robots" / "baxter.yaml")
    return d


@pytest.mark.parametrize("path", sorted((ROOT / "scenarios").glob("*.yaml")))
def test_shipped_scenarios_load_and_build(path):
    from wbc.world.world import World

    sc = load_scenario(path)
    assert isinstance(sc, Scenario) and sc.source == path
    world = World(sc, camera=False)
    world.robot.clock.sleep_until(0.05)
    assert world.robot.wrench() is not None


def test_default_scenario_is_the_carry_with_an_obstacle_at_4_s():
    sc = load_scenario(ROOT / "scenarios" / "default.yaml")
    assert sc.physics.timestep == 0.002 and sc.ft_sensor.rate == 50 and sc.camera.rate == 30
    (ob,) = sc.obstacles
    times = [w.t for w in ob.path]
    assert 3.0 <= times[2] <= 4.5 and times[-1] > 5.0       # arrives near 4 s, then leaves


def check(tmp_path, data, field: str, value, words: str):
    p = write(tmp_path, data)
    with pytest.raises(ConfigError) as e:
        load_scenario(p)
    err = e.value
    assert err.file == str(p)
    assert err.field == field
    assert err.value == value
    msg = str(err)
    assert str(p) in msg and field in msg and words in msg


def test_unknown_key(tmp_path, base):
    base["box"]["colour"] = "brown"
    check(tmp_path, base, "box.colour", "brown", "unknown key")


def test_unknown_top_level_key(tmp_path, base):
    base["obstacle"] = []
    check(tmp_path, base, "obstacle", [], "unknown key")


def test_wrong_type(tmp_path, base):
    base["box"]["mass"] = "heavy"
    check(tmp_path, base, "box.mass", "heavy", "valid number")


def test_bad_value(tmp_path, base):
    base["box"]["mass"] = -1.0
    check(tmp_path, base, "box.mass", -1.0, "greater than 0")


def test_bad_value_deep_in_a_list(tmp_path, base):
    base["obstacles"][0]["path"][1]["t"] = -2.0
    check(tmp_path, base, "obstacles[0].path[1].t", -2.0, "greater than or equal to 0")


def test_obstacle_size_must_fit_its_shape(tmp_path, base):
    base["obstacles"][0]["size"] = [0.05]
    p = write(tmp_path, base)
    with pytest.raises(ConfigError, match=r"obstacles\[0\].*capsule needs 2 size"):
        load_scenario(p)


def test_obstacle_path_times_must_increase(tmp_path, base):
    base["obstacles"][0]["path"][2]["t"] = 1.0
    with pytest.raises(ConfigError, match="path times must increase"):
        load_scenario(write(tmp_path, base))


def test_unknown_partner_parameter(tmp_path, base):
    base["partner"]["params"] = {"stiffnes_u": 500}
    with pytest.raises(ConfigError, match="unknown partner parameter 'stiffnes_u'") as e:
        load_scenario(write(tmp_path, base))
    assert e.value.field == "partner.params.stiffnes_u" and e.value.value == 500


def test_partner_parameter_out_of_bounds(tmp_path, base):
    base["partner"]["params"] = {"reaction_delay": 3.0}
    with pytest.raises(ConfigError, match=r"reaction_delay.*\[0.0, 1.0\] s, got 3.0") as e:
        load_scenario(write(tmp_path, base))
    assert e.value.field == "partner.params.reaction_delay" and e.value.value == 3.0


def test_camera_range_and_intervals(tmp_path, base):
    base["camera"]["range"] = [3.0, 1.0]
    with pytest.raises(ConfigError, match="far > near"):
        load_scenario(write(tmp_path, base))
    base["camera"]["range"] = [0.5, 4.0]
    base["ft_sensor"]["dropouts"] = [[2.0, 1.0]]
    with pytest.raises(ConfigError, match="end > start") as e:
        load_scenario(write(tmp_path, base))
    assert e.value.field == "ft_sensor.dropouts[0]" and e.value.value == [2.0, 1.0]
    base["ft_sensor"]["dropouts"] = []
    base["camera"]["dropouts"] = [[1.0, 2.0], [3.0, 3.0]]
    with pytest.raises(ConfigError, match="end > start") as e:
        load_scenario(write(tmp_path, base))
    assert e.value.field == "camera.dropouts[1]" and e.value.value == [3.0, 3.0]


def test_not_yaml(tmp_path):
    p = tmp_path / "broken.yaml"
    p.write_text("box: {mass: 1\n  size: [")
    with pytest.raises(ConfigError, match="not valid YAML") as e:
        load_scenario(p)
    assert e.value.file == str(p)


def test_q0_must_name_controlled_joints_within_limits(tmp_path, base):
    from wbc.world.world import World

    base["robot"]["q0"]["right_elbow"] = 0.1
    p = write(tmp_path, base)
    with pytest.raises(ConfigError) as e:
        World(p, camera=False)
    assert e.value.field == "robot.q0.right_elbow" and e.value.file == str(p)
    del base["robot"]["q0"]["right_elbow"]
    base["robot"]["q0"]["right_e1"] = 3.0
    p = write(tmp_path, base)
    with pytest.raises(ConfigError, match="outside the joint limits") as e:
        World(p, camera=False)
    assert e.value.field == "robot.q0.right_e1" and e.value.value == 3.0


def test_robot_description_is_resolved_next_to_the_scenario(tmp_path, base):
    base["robot"]["description"] = "../robots/nope.yaml"
    sc = load_scenario(write(tmp_path, base))
    with pytest.raises(ConfigError, match="robot description file not found") as e:
        sc.robot_path()
    assert e.value.field == "robot.description"


def test_servo_gains_name_controlled_joints(tmp_path, base):
    from wbc.world.world import World

    base["robot"]["servo"] = {"kp": {"right_s9": 100.0}}
    with pytest.raises(ConfigError) as e:
        World(write(tmp_path, base), camera=False)
    assert e.value.field == "robot.servo.kp.right_s9"


# ------------------------------------------------------------------ issue 16
@pytest.fixture()
def full() -> dict:
    """The default scenario with every field written out (defaults included)."""
    import json

    d = json.loads(load_scenario(ROOT / "scenarios" / "default.yaml").model_dump_json())
    d["robot"]["description"] = str(ROOT / "robots" / "baxter.yaml")
    d["robot"]["servo"]["kp"] = {"right_e1": 500.0}
    d["partner"]["interference"] = [{"start": 2.0, "delta": 3.0, "rise": 0.5, "hold": 1.0}]
    return d


def put(d: dict, path: tuple, value) -> None:
    for p in path[:-1]:
        d = d[p]
    d[path[-1]] = value


@pytest.mark.parametrize("field, path", [
    ("carry.displacement[1]", ("carry", "displacement", 1)),
    ("obstacles[0].path[2].pos[0]", ("obstacles", 0, "path", 2, "pos", 0)),
    ("physics.gravity[2]", ("physics", "gravity", 2)),
    ("camera.pos[1]", ("camera", "pos", 1)),
    ("robot.servo.kp.right_e1", ("robot", "servo", "kp", "right_e1")),
    ("camera.noise.axial[0]", ("camera", "noise", "axial", 0)),
    ("ft_sensor.force_noise", ("ft_sensor", "force_noise")),
    ("carry.duration", ("carry", "duration")),
    ("duration", ("duration",)),
    ("partner.interference[0].rise", ("partner", "interference", 0, "rise")),
])
@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -float("inf")])
def test_a_non_finite_number_anywhere_is_named(tmp_path, full, capsys, field, path, bad):
    """NaN or inf in a vector, a gain, a noise or a duration: exit 2 naming the
    file, the field and the value (`wbc check` accepted them all)."""
    from wbc.cli import EXIT_BAD_INPUT, main

    put(full, path, bad)
    p = write(tmp_path, full)
    assert main(["check", str(p)]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert str(p) in err and f"field '{field}'" in err and f"(got {bad!r})" in err
    assert "finite number" in err


def test_nan_gravity_is_blamed_on_the_scenario(tmp_path, full):
    full["physics"]["gravity"] = [0.0, 0.0, float("nan")]
    p = write(tmp_path, full)
    with pytest.raises(ConfigError, match="finite number") as e:
        load_scenario(p)
    assert (e.value.file, e.value.field) == (str(p), "physics.gravity[2]")
    assert math.isnan(e.value.value)


def test_the_lift_cue_must_come_before_the_end(tmp_path, base):
    base["duration"] = 5.0
    base["carry"]["start_time"] = 6.0
    check(tmp_path, base, "carry.start_time", 6.0, "before the end of the scenario")
    base["carry"]["start_time"] = 4.9
    assert load_scenario(write(tmp_path, base)).carry.start_time == 4.9


@pytest.mark.parametrize("field", ["partner.seed", "seed"])
def test_a_negative_seed_is_refused_at_load(tmp_path, base, field):
    if field == "seed":
        base["seed"] = -5
    else:
        base["partner"]["seed"] = -5
    check(tmp_path, base, field, -5, "greater than or equal to 0")


def test_an_up_vector_along_the_view_is_refused(tmp_path, base):
    cam = base["camera"]
    d = [b - a for a, b in zip(cam["pos"], cam["look_at"], strict=True)]
    cam["up"] = [2 * x for x in d]
    check(tmp_path, base, "camera.up", [2 * x for x in d], "along the viewing direction")
    cam["up"] = [0.0, 0.0, 0.0]
    check(tmp_path, base, "camera.up", [0.0, 0.0, 0.0], "must not be zero")


@pytest.mark.parametrize("field, path, value", [
    ("robot.pad.size[0]", ("robot", "pad", "size", 0), 1e9),
    ("box.size[1]", ("box", "size", 1), 1e300),
    ("obstacles[0].size[0]", ("obstacles", 0, "size", 0), 1e300),
    ("physics.gravity[0]", ("physics", "gravity", 0), -1e300),
    ("obstacles[0].rgba[0]", ("obstacles", 0, "rgba", 0), 1e300),
    ("floor_z", ("floor_z",), -1e300),
])
def test_huge_geometry_is_refused_at_load(tmp_path, full, field, path, value):
    """Sizes, positions and gravity past any carry overflowed the world's
    geometry (OverflowError, NaN states, MuJoCo's 'number is too large')."""
    put(full, path, value)
    check(tmp_path, full, field, value, "less than or equal to" if value > 0
          else "greater than or equal to")


def test_a_floor_above_the_box_names_floor_z(tmp_path, base, capsys):
    """MuJoCo said "unrecognized name 'stand'" (no stand fits under the box)."""
    from wbc.cli import EXIT_BAD_INPUT, main

    base["floor_z"] = 2.0
    p = write(tmp_path, base)
    assert main(["check", str(p)]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert str(p) in err and "field 'floor_z'" in err and "(got 2.0)" in err
    assert "below the box's bottom" in err and "stand" in err
    base["box"]["support"] = False                # on the floor is no better than under it
    check_world(tmp_path, base, "floor_z", 2.0, "below the box's bottom")


def check_world(tmp_path, data, field: str, value, words: str):
    from wbc.world.world import World

    p = write(tmp_path, data)
    load_scenario(p)                              # the schema cannot see it
    with pytest.raises(ConfigError) as e:
        World(p, camera=False)
    err = e.value
    assert (err.file, err.field) == (str(p), field) and err.value == value
    assert words in str(err)


def test_a_model_mujoco_rejects_names_the_scenario_field(tmp_path, base):
    """A box of 1e-300 kg passes the schema (> 0); MuJoCo refuses it: the error
    names the box, the section of the element MuJoCo names."""
    base["box"]["mass"] = 1e-300
    p = write(tmp_path, base)
    from wbc.world.world import World

    with pytest.raises(ConfigError, match="MuJoCo rejected the generated model.*mjMINVAL") as e:
        World(p, camera=False)
    assert e.value.file == str(p) and e.value.field == "box"
    assert e.value.value["mass"] == 1e-300
