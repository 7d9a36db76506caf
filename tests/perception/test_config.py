"""Perception config: defaults, the shipped file, and ConfigErrors that name file, field, value."""

from __future__ import annotations

import pytest
import yaml

from wbc.config.perception import PerceptionConfig, load_perception_config
from wbc.errors import ConfigError
from wbc.perception.pipeline import Perception

from .conftest import CONFIG


def write(tmp_path, data: dict):
    p = tmp_path / "perception.yaml"
    p.write_text(yaml.safe_dump(data))
    return p


def test_shipped_config_loads_and_defaults_are_consistent():
    cfg = load_perception_config(CONFIG)
    assert cfg.voxel.size == pytest.approx(0.02)
    assert cfg.self_filter.body, "the shipped config must cover the robot's body"
    assert cfg.self_filter.margin < 0.10, "margin must stay below the repulsion's L_min"
    PerceptionConfig().check()


def test_unknown_key_names_file_and_field(tmp_path):
    p = write(tmp_path, {"voxel": {"size": 0.02, "sise": 0.03}})
    with pytest.raises(ConfigError) as e:
        load_perception_config(p)
    assert e.value.file == str(p)
    assert e.value.field == "voxel.sise"
    assert "unknown key" in str(e.value)


def test_bad_value_names_field_and_value(tmp_path):
    p = write(tmp_path, {"voxel": {"size": -0.01}})
    with pytest.raises(ConfigError) as e:
        load_perception_config(p)
    assert e.value.field == "voxel.size" and e.value.value == -0.01
    assert str(p) in str(e.value) and "-0.01" in str(e.value)


def test_timing_order_is_checked(tmp_path):
    p = write(tmp_path, {"timing": {"fresh_timeout": 0.5, "stop_timeout": 0.2}})
    with pytest.raises(ConfigError) as e:
        load_perception_config(p)
    assert e.value.field == "timing" and "stop_timeout" in str(e.value)


def test_cross_section_check_names_the_field(tmp_path):
    p = write(tmp_path, {"roi": {"max_distance": 0.2}, "distance": {"max_distance": 0.4}})
    with pytest.raises(ConfigError) as e:
        load_perception_config(p)
    assert e.value.field == "roi.max_distance" and e.value.value == 0.2
    assert e.value.file == str(p)


def test_unknown_frames_are_named(tmp_path, robot):
    p = write(tmp_path, {"self_filter": {"body": {"no_such_link": [
        {"a": [0, 0, 0], "b": [0, 0, 0.1], "radius": 0.1}]}}})
    with pytest.raises(ConfigError) as e:
        Perception(robot, load_perception_config(p))
    assert e.value.field == "self_filter.body.no_such_link" and e.value.file == str(p)

    p = write(tmp_path, {"exclusion": {"regions": [{"frame": "nowhere",
                                                    "half_extents": [0.1, 0.1, 0.1]}]}})
    with pytest.raises(ConfigError) as e:
        Perception(robot, p)
    assert e.value.field == "exclusion.regions[0].frame" and e.value.value == "nowhere"

    p = write(tmp_path, {"static": [{"frame": "ee", "half_extents": [0.1, 0.1, 0.1]}]})
    with pytest.raises(ConfigError) as e:
        Perception(robot, p)
    assert e.value.field == "static[0].frame"


def test_dbscan_with_grown_18_neighbourhood_is_refused(tmp_path):
    p = write(tmp_path, {"segment": {"method": "dbscan", "connectivity": 18, "gap": 2}})
    with pytest.raises(ConfigError) as e:
        load_perception_config(p)
    assert e.value.field == "segment"


@pytest.mark.parametrize("data, field", [
    ({"shape": {"method": "cube"}}, "shape.method"),
    ({"shape": {"pad": -0.01}}, "shape.pad"),
    ({"motion": {"alpha": 0.0}}, "motion.alpha"),
    ({"motion": {"smooth": -0.1}}, "motion.smooth"),
])
def test_shape_and_motion_sections_are_checked(tmp_path, data, field):
    with pytest.raises(ConfigError) as e:
        load_perception_config(write(tmp_path, data))
    assert e.value.field == field


def test_shape_and_motion_can_be_switched_off(robot, tmp_path, perception):
    cfg = load_perception_config(write(tmp_path, {"shape": {"method": "none"},
                                                  "motion": {"method": "none"}}))
    from wbc.perception.tracker import ObstacleTracker

    assert ObstacleTracker(Perception(robot, cfg)).motion is None
    assert ObstacleTracker(perception).motion is not None
