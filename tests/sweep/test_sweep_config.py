"""The sweep YAML (wbc.config.sweep): variants by field path, validated as scenarios."""

from __future__ import annotations

import pytest
import yaml

from tests.conftest import ROOT
from wbc.cli import EXIT_BAD_INPUT, EXIT_OK, main
from wbc.config.sweep import Range, load_sweep, parse_partners
from wbc.errors import ConfigError


def _sweep(tmp_path, **doc):
    doc.setdefault("experiments", ["force-control"])
    p = tmp_path / "s.yaml"
    p.write_text(yaml.safe_dump(doc, sort_keys=False))
    return p


def test_a_grid_of_variants_sets_each_field_in_each_scenario(tmp_path):
    s = load_sweep(_sweep(tmp_path, partners="1-3,7", experiments=["force-control", "obstacle"],
                          variants={"box.mass": [0.8, 1.5],
                                    "partner.params.pace": {"start": 0.9, "stop": 1.1, "num": 3},
                                    "obstacles[0].path[2].t": [3.5]}))
    assert s.config.partners == [1, 2, 3, 7]
    assert len(s.variants) == 2 * 3 * 1
    assert len(s.runs()) == 6 * 2 * 4
    assert len(set(s.runs())) == len(s.runs())
    v = s.variants[4]                                # product order: mass, then pace
    assert v.values == {"box.mass": 1.5, "partner.params.pace": pytest.approx(1.0),
                        "obstacles[0].path[2].t": 3.5}
    sc = v.scenario
    assert sc["box"]["mass"] == 1.5 and sc["partner"]["params"] == {"pace": pytest.approx(1.0)}
    assert sc["obstacles"][0]["path"][2]["t"] == 3.5
    # everything else is the base scenario's (scenarios/default.yaml)
    assert sc["box"]["friction"] == 0.6 and sc["obstacles"][0]["path"][3]["t"] == 5.0
    assert s.base == ROOT / "scenarios" / "default.yaml"


def test_zip_takes_the_ith_value_of_each_field(tmp_path):
    s = load_sweep(_sweep(tmp_path, combine="zip",
                          variants={"box.mass": [0.8, 1.2], "box.friction": [0.5, 0.7]}))
    assert [v.values for v in s.variants] == [{"box.mass": 0.8, "box.friction": 0.5},
                                               {"box.mass": 1.2, "box.friction": 0.7}]
    with pytest.raises(ConfigError, match="same number of values"):
        load_sweep(_sweep(tmp_path, combine="zip",
                          variants={"box.mass": [0.8, 1.2], "box.friction": [0.5]}))


def test_ranges_include_both_ends():
    assert Range(start=1.0, stop=2.0, num=5).values() == [1.0, 1.25, 1.5, 1.75, 2.0]
    assert Range(start=0.5, stop=0.8, step=0.1).values() == pytest.approx([0.5, 0.6, 0.7, 0.8])
    assert Range(start=3.0, stop=9.0, num=1).values() == [3.0]
    with pytest.raises(ValueError, match="exactly one"):
        Range(start=0.0, stop=1.0)


@pytest.mark.parametrize("variants, field, words, value", [
    ({"box.mas": [1.0]}, "variants.box.mas", "no such scenario field", None),
    ({"box.mass": [1.0, -2.0]}, "variants.box.mass[1]", "greater than 0", "-2.0"),
    ({"partner.params.pace": [9.0]}, "variants.partner.params.pace[0]", "[0.2, 5.0]", "9.0"),
    ({"obstacles[3].size": [[0.1]]}, "variants.obstacles[3].size", "1 item(s)", None),
    ({"box.mass.x": [1.0]}, "variants.box.mass.x", "has no field", None),
    ({"box.mass": []}, "variants", "empty list", None),
    ({"box.slip_distance": [0.2]}, "variants.box.slip_distance[0]", "drop_distance", "0.2"),
])
def test_a_bad_variant_names_file_field_and_value(tmp_path, variants, field, words, value):
    p = _sweep(tmp_path, variants=variants)
    with pytest.raises(ConfigError) as exc:
        load_sweep(p)
    msg = str(exc.value)
    assert str(p) in msg and f"field '{field}" in msg and words in msg
    if value is not None:
        assert f"(got {value})" in msg


@pytest.mark.parametrize("doc, field, words", [
    ({"experiments": ["force-contrl"]}, "experiments[0]", "force-control"),
    ({"experiments": []}, "experiments", "at least 1"),
    ({"partners": "4-1"}, "partners", "bad partner list"),
    ({"partners": [1, -5]}, "partners", ">= 0"),
    ({"partner": "1-4"}, "partner", "unknown key"),
    ({"scenario": "nope.yaml"}, "scenario", "not found"),
    ({"variants": {"box.mass": {"start": 1.0, "stop": 2.0}}}, "variants.box.mass", "exactly one"),
])
def test_a_bad_sweep_is_one_clear_error(tmp_path, doc, field, words):
    p = _sweep(tmp_path, **doc)
    with pytest.raises(ConfigError) as exc:
        load_sweep(p)
    assert str(p) in str(exc.value) and f"field '{field}'" in str(exc.value)
    assert words in str(exc.value)


def test_wbc_check_and_wbc_sweep_report_a_bad_sweep_in_one_line(tmp_path, capsys):
    good = ROOT / "sweeps" / "partners64.yaml"
    bad = _sweep(tmp_path, variants={"box.mass": ["heavy"]})
    assert main(["check", str(good)]) == EXIT_OK
    assert "partners64.yaml: ok (sweep)" in capsys.readouterr().out
    assert main(["check", str(bad)]) == EXIT_BAD_INPUT
    assert main(["sweep", str(bad), "--out", str(tmp_path / "out")]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2
    for line in err:
        assert str(bad) in line and "variants.box.mass[0]" in line and "'heavy'" in line
    assert not (tmp_path / "out").exists()           # refused before any folder or Ray


def test_the_default_sweep_is_the_five_experiments_over_64_partners():
    s = load_sweep(ROOT / "sweeps" / "partners64.yaml")
    assert s.config.partners == list(range(1, 65))
    assert len(s.config.experiments) == 5 and len(s.variants) == 1
    assert len(s.runs()) == 320


def test_partner_lists():
    assert parse_partners("1-4") == [1, 2, 3, 4]
    assert parse_partners("1,3,7-9,3") == [1, 3, 7, 8, 9]
    for bad in ("4-1", "1,,2", "a", "1-", "-3"):
        with pytest.raises(ValueError, match="bad partner list"):
            parse_partners(bad)
