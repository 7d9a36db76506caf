"""``wbc report DIR``: the results' metrics and figures on one page."""

from __future__ import annotations

import json
import re

import pytest

from wbc.cli import EXIT_BAD_INPUT, EXIT_OK, main
from wbc.errors import WbcError
from wbc.report import find_results, write_report


def _png(path) -> None:
    from PIL import Image

    Image.new("RGB", (40, 30), (200, 30, 30)).save(path)


def _experiment(d, name: str, force_max: float, dropped: bool = False) -> None:
    d.mkdir(parents=True)
    per = {f"partner_{s}": {"force_err_max_N": force_max - s * 0.1, "force_err_rms_N": 1.2,
                            "ee_dev_max_m": 0.0123, "min_obstacle_dist_m": 0.074,
                            "dropped": dropped and s == 2, "crushed": False, "collisions": 0,
                            "joint_limit_violations": 0, "qp_failures": 0} for s in (1, 2)}
    worst = dict(per["partner_1"], dropped=dropped)
    _png(d / "force.png")
    _png(d / "joints.png")
    (d / "metrics.json").write_text(json.dumps({
        "experiment": name, "partners": [1, 2], "per_partner": per, "worst": worst,
        "figures": [str(d / "force.png"), str(d / "joints.png")]}))


@pytest.fixture()
def results(tmp_path):
    _experiment(tmp_path / "fc", "force-control", 2.5)
    _experiment(tmp_path / "obs", "obstacle", 13.1, dropped=True)
    (tmp_path / "obs" / "replay.html").write_text("<!DOCTYPE html><title>r</title>")
    run = tmp_path / "run"
    run.mkdir()
    (run / "metrics.json").write_text(json.dumps({"force_err_max_N": 4.2, "collisions": 0,
                                                  "dropped": False}))
    (run / "carry_stage.json").write_text("{}")
    return tmp_path


def test_the_report_gathers_every_result(results):
    found = find_results(results)
    assert [r.name for r in found] == ["force-control", "obstacle", "main job"]
    page = write_report(results).read_text()
    assert page.startswith("<!DOCTYPE html>")
    # one row per result in the summary table, with units in the headers
    assert "force error, max (N)" in page and "EE deviation, max (mm)" in page
    assert page.count("<tr><th><a href=") == 3
    assert ">12.3<" in page and ">74.0<" in page                     # m -> mm
    # cells coloured by meaning: ±3 N / ±5 N bands, a drop
    assert re.search(r'<td class="ok">2\.40</td>', page)
    assert re.search(r'<td class="warn">4\.20</td>', page)
    assert re.search(r'<td class="bad">13\.0</td>', page)
    assert re.search(r'<td class="bad">yes</td>', page)
    # per-partner tables, embedded figures, the replay linked
    assert page.count("partner 1") >= 2
    assert page.count("data:image/png;base64,") == 4
    assert 'href="obs/replay.html"' in page


def test_the_report_can_link_its_figures(results, tmp_path):
    out = write_report(results, results / "site" / "index.html", link=True, title="T")
    page = out.read_text()
    assert "data:image" not in page and 'src="../fc/force.png"' in page
    assert "<title>T</title>" in page


def test_the_report_says_what_is_missing(tmp_path):
    with pytest.raises(WbcError, match="no such folder"):
        write_report(tmp_path / "nope")
    with pytest.raises(WbcError, match="no metrics.json"):
        write_report(tmp_path)
    (tmp_path / "bad").mkdir()
    (tmp_path / "bad" / "metrics.json").write_text("{not json")
    with pytest.raises(WbcError, match=r"bad/metrics\.json: not a readable"):
        write_report(tmp_path)


def test_wbc_report_on_the_command_line(results, capsys):
    assert main(["report", str(results)]) == EXIT_OK
    out = capsys.readouterr().out
    assert "report.html: 3 result(s)" in out and (results / "report.html").is_file()
    assert main(["report", str(results / "missing")]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("wbc report: error:")


@pytest.mark.parametrize("data, words", [
    ({"a": 1}, "none of the known metrics"),
    ([1, 2], "got list"),
    ({"force_err_max_N": "big"}, "'force_err_max_N' is not a number"),
    ({"experiment": "obstacle", "worst": {}, "per_partner": []}, "per_partner"),
    ({"experiment": "obstacle", "worst": {}, "per_partner": {}}, "per_partner"),
])
def test_a_metrics_json_that_is_not_one_is_refused_naming_the_file(tmp_path, capsys, data,
                                                                   words):
    (tmp_path / "x").mkdir()
    f = tmp_path / "x" / "metrics.json"
    f.write_text(json.dumps(data))
    assert main(["report", str(tmp_path)]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert str(f) in err and "not a wbc" in err and words in err
    assert not (tmp_path / "report.html").exists()


def test_an_interrupted_experiment_is_marked_incomplete(results, capsys):
    f = results / "fc" / "metrics.json"
    m = json.loads(f.read_text())
    m.update(complete=False, interrupted=True, partners_planned=[1, 2, 3, 4])
    f.write_text(json.dumps(m))
    assert main(["report", str(results)]) == EXIT_OK
    err = capsys.readouterr().err
    assert "incomplete (interrupted): 2 of 4 partners" in err
    page = (results / "report.html").read_text()
    assert "(incomplete)" in page and "incomplete (interrupted): 2 of 4 partners" in page
