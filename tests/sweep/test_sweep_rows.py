"""A sweep's rows (wbc.sweep.results) and its report page (wbc.sweep.report), without Ray."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import yaml

from wbc.config.sweep import load_sweep
from wbc.errors import WbcError
from wbc.sweep import results as R
from wbc.sweep.report import distribution, summary, write_sweep_report


def _sweep(tmp_path, variants=None, partners="1-3", experiments=("force-control",)):
    p = tmp_path / "s.yaml"
    p.write_text(yaml.safe_dump({"name": "t", "experiments": list(experiments),
                                 "partners": partners, "variants": variants or {}}))
    return load_sweep(p)


def test_rows_stream_one_per_line_and_a_torn_last_line_is_skipped(tmp_path):
    w = R.RowWriter(tmp_path)
    w.write(R.metric_row("force-control", 0, {}, 1, {"force_err_max_N": 1.0}))
    w.write(R.metric_row("force-control", 0, {}, 2, error="WbcError: bad"))
    w.close()
    with open(tmp_path / R.ROWS, "a") as f:               # killed while writing a row
        f.write('{"key": "force-control|v0|p3", "force_err')
    rows = R.read_rows(tmp_path)
    assert [r["key"] for r in rows] == ["force-control|v0|p1", "force-control|v0|p2"]
    w = R.RowWriter(tmp_path)                             # resumed: the next row on its own line
    w.write(R.metric_row("force-control", 0, {}, 3, {"force_err_max_N": 3.0}))
    w.close()
    assert [r["partner"] for r in R.read_rows(tmp_path)] == [1, 2, 3]
    (tmp_path / R.ROWS).write_text('nonsense\n{"key": "a"}\n')
    with pytest.raises(WbcError, match="line 1 is not a JSON row"):
        R.read_rows(tmp_path)


def test_resume_counts_only_finished_runs_of_the_same_variant(tmp_path):
    s = _sweep(tmp_path, variants={"box.mass": [1.0, 1.5]})
    rows = [R.metric_row("force-control", 0, {"box.mass": 1.0}, 1, {"x": 1}),
            R.metric_row("force-control", 0, {"box.mass": 1.0}, 2, error="boom"),
            R.metric_row("force-control", 1, {"box.mass": 1.2}, 1, {"x": 1})]   # changed since
    assert R.done_keys(s, rows) == {"force-control|v0|p1"}


def test_resume_refuses_a_folder_of_another_base_scenario(tmp_path):
    s = _sweep(tmp_path)
    R.write_spec(tmp_path, s)
    R.check_resume(tmp_path, s)                           # the same sweep: fine
    other = json.loads((tmp_path / R.SPEC).read_text())
    other["fingerprint"]["base_scenario"]["box"]["mass"] = 9.0
    (tmp_path / R.SPEC).write_text(json.dumps(other))
    with pytest.raises(WbcError, match="another base scenario"):
        R.check_resume(tmp_path, s)


def test_each_variant_is_written_as_a_scenario_wbc_experiment_loads(tmp_path):
    from wbc.world.scenario import load_scenario

    s = _sweep(tmp_path, variants={"box.mass": [1.0, 1.5], "partner.params.pace": [1.1]})
    out = tmp_path / "out"
    out.mkdir()
    R.write_spec(out, s)
    sc = load_scenario(out / "variants" / "v1.yaml")
    assert sc.box.mass == 1.5 and sc.partner.params == {"pace": 1.1}
    assert sc.model_dump(mode="json") == s.variants[1].scenario


def test_the_distribution_is_median_p95_and_worst():
    v = np.arange(1.0, 21.0)                              # 1 ... 20
    d = distribution(v)
    assert d["median"] == pytest.approx(10.5)
    assert d["p95"] == pytest.approx(19.05)               # 1 + 0.95 * 19 (linear)
    assert d["worst"] == 20.0 and d["n"] == 20
    d = distribution(v, small_is_bad=True)                # a distance: the small tail
    assert d["p95"] == pytest.approx(1.95) and d["worst"] == 1.0
    assert math.isnan(distribution(np.array([]))["median"])
    d = distribution(np.array([math.inf, math.inf, 0.2]), small_is_bad=True)  # no obstacle
    assert d["median"] == math.inf and d["worst"] == 0.2
    d = distribution(np.array([math.inf] * 4))                      # never an obstacle
    assert d["median"] == d["p95"] == d["worst"] == math.inf


def _rows():
    rng = np.random.default_rng(3)
    rows = []
    for e in ("force-control", "obstacle"):
        for p in range(1, 11):
            m = {"force_err_max_N": float(rng.uniform(0.5, 2.0)) + (3.0 if p == 7 else 0.0),
                 "ee_dev_max_m": 0.002, "carried_force_err_max_N": 1.0, "force_err_rms_N": 0.3,
                 "min_obstacle_dist_m": math.inf if e == "force-control" else 0.1 + 0.01 * p,
                 "dropped": p == 3 and e == "obstacle", "crushed": False,
                 "collisions": 2 if p == 4 and e == "obstacle" else 0, "qp_failures": 0,
                 "joint_limit_violations": 0}
            rows.append(R.metric_row(e, 0, {}, p, m))
    rows.append(R.metric_row("obstacle", 0, {}, 11, error="RuntimeError: boom"))
    return rows


def test_the_summary_counts_events_per_experiment_and_skips_failed_runs():
    rows = _rows()
    S = summary(rows, ["force-control", "obstacle"])
    assert S["obstacle"]["runs"] == 10 and S["obstacle"]["dropped"] == 1
    assert S["obstacle"]["collisions"] == 1 and S["force-control"]["dropped"] == 0
    fc = [r["force_err_max_N"] for r in rows if r["experiment"] == "force-control"]
    assert S["force-control"]["force_err_max_N"]["worst"] == max(fc)
    assert S["force-control"]["force_err_max_N"]["p95"] == pytest.approx(np.percentile(fc, 95))
    assert S["obstacle"]["min_obstacle_dist_m"]["worst"] == pytest.approx(0.11)
    assert S["force-control"]["min_obstacle_dist_m"]["worst"] == math.inf


def test_the_report_page_shows_distributions_worst_runs_and_failures(tmp_path):
    s = _sweep(tmp_path, partners="1-11", experiments=("force-control", "obstacle"))
    R.write_spec(tmp_path, s)
    w = R.RowWriter(tmp_path)
    for r in _rows():
        w.write(r)
    w.close()
    worst = tmp_path / "worst" / "force-control-v0-p7"
    worst.mkdir(parents=True)
    from PIL import Image

    Image.new("RGB", (30, 20), (10, 200, 10)).save(worst / "force.png")
    page = write_sweep_report(tmp_path).read_text()
    assert page.startswith("<!DOCTYPE html>")
    assert "21 of 22 run(s)" in page and "1 failed" in page and "incomplete" in page
    assert "RuntimeError: boom" in page
    for k in ("force_err_max_N", "ee_dev_max_m", "min_obstacle_dist_m"):
        assert (tmp_path / f"sweep_{k}.png").stat().st_size > 0
    assert page.count("data:image/png;base64,") >= 4        # 3+ distributions, 1 worst run
    assert "partner 7, v0" in page                         # the worst force-control run
    assert page.index("partner 7, v0") < page.index("<h3>obstacle</h3>")


def test_a_killed_drivers_ray_folder_is_removed_by_the_next_sweep(tmp_path, monkeypatch):
    import os
    import tempfile

    from wbc.sweep.runner import _remove_stale_temp

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    dead = tmp_path / "wbc-ray-999999-abc"                  # no such process
    live = tmp_path / f"wbc-ray-{os.getppid()}-def"         # a running one (pytest's parent)
    other = tmp_path / "wbc-ray-notapid-x"
    for d in (dead, live, other):
        (d / "logs").mkdir(parents=True)
    _remove_stale_temp()
    assert not dead.exists() and live.exists() and other.exists()
