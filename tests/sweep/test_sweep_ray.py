"""``wbc sweep`` on Ray: a 4-run sweep on 2 workers equals ``wbc experiment``; a
killed sweep keeps its rows and ``--resume`` runs only the rest.

Short carries (``carry.duration`` 2 s, 3.5 s of simulation) keep these fast;
the metrics are whatever such a carry gives: the tests compare runs, not targets.
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time

import pytest
import yaml

from tests.conftest import ROOT
from wbc.cli import EXIT_BAD_INPUT, EXIT_FAILED, EXIT_OK, main
from wbc.sweep.results import read_rows

pytest.importorskip("ray")

SHORT = {"carry.duration": [2.0], "duration": [3.5]}


def _write(tmp_path, partners, variants=None):
    p = tmp_path / "sweep.yaml"
    p.write_text(yaml.safe_dump({"name": "t", "experiments": ["force-control"],
                                 "partners": partners, "variants": {**SHORT, **(variants or {})}}))
    return p


def _same(a, b) -> bool:
    return a == b or (isinstance(a, float) and isinstance(b, float) and math.isnan(a)
                      and math.isnan(b))


def _expected_rc(rows) -> int:
    return EXIT_FAILED if any(r.get("dropped") or r.get("crushed") or "error" in r
                              for r in rows) else EXIT_OK


def test_a_4_run_sweep_on_2_workers_equals_wbc_experiment(tmp_path, capsys):
    from wbc.transport.experiments import run_experiment

    f = _write(tmp_path, "1-2", {"box.mass": [1.0, 1.2]})
    out = tmp_path / "out"
    rc = main(["sweep", str(f), "--out", str(out), "--workers", "2", "--worst", "1"])
    cap = capsys.readouterr()
    rows = read_rows(out)
    assert rc == _expected_rc(rows)
    assert "on 2 CPU(s)" in cap.out and "not deterministic" not in cap.err
    assert sorted(r["key"] for r in rows) == sorted(
        f"force-control|v{v}|p{p}" for v in (0, 1) for p in (1, 2))
    assert all("error" not in r and math.isfinite(r["force_err_max_N"]) for r in rows)
    assert [ln for ln in cap.err.splitlines() if ln.startswith("  [")][-1].startswith("  [4/4]")
    # a row is `wbc experiment` for the same seed and variant, metric for metric
    row = next(r for r in rows if r["key"] == "force-control|v1|p2")
    assert row["variant_values"]["box.mass"] == 1.2
    res = run_experiment("force-control", tmp_path / "exp", seed=2,
                         scenario=out / "variants" / "v1.yaml")
    exp = res["per_partner"]["partner_2"]
    assert all(_same(v, row[k]) for k, v in exp.items()), \
        {k: (v, row[k]) for k, v in exp.items() if not _same(v, row[k])}
    other = next(r for r in rows if r["key"] == "force-control|v0|p2")
    assert other["force_err_max_N"] != row["force_err_max_N"]     # the variant did change it
    # the report: distributions and the worst run with its figures (re-run identically)
    worst = max(rows, key=lambda r: r["force_err_max_N"])
    wdir = out / "worst" / f"force-control-v{worst['variant']}-p{worst['partner']}"
    assert (wdir / "force.png").stat().st_size > 0
    m = json.loads((wdir / "metrics.json").read_text())
    assert m["sweep_row"] == worst["key"]
    page = (out / "report.html").read_text()
    assert "Distributions" in page and "The worst runs" in page and "data:image/png" in page


def test_a_killed_sweep_keeps_its_rows_and_resume_runs_only_the_rest(tmp_path, capsys):
    f = _write(tmp_path, "1-4")
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "wbc.cli", "sweep", str(f), "--out", str(out),
           "--workers", "2", "--worst", "0"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True, cwd=ROOT)
    try:
        deadline = time.monotonic() + 600
        while not read_rows(out) and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.5)
    finally:                          # killed: the driver and the Ray it started
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    first = read_rows(out)
    assert 1 <= len(first) < 4, "the sweep should have been killed mid-way"
    # without --resume the folder (another run's results) is refused
    assert main(["sweep", str(f), "--out", str(out), "--workers", "2"]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert "did not finish" in err and "pid" in err              # its stale lock, said
    assert "holds the results of another run" in err and "--force" in err
    rc = main(["sweep", str(f), "--out", str(out), "--workers", "2", "--worst", "0",
               "--resume"])
    cap = capsys.readouterr()
    rows = read_rows(out)
    assert rc == _expected_rc(rows)
    assert sorted(r["partner"] for r in rows) == [1, 2, 3, 4]
    assert f"({4 - len(first)} now, {len(first)} kept)" in cap.out
    kept = {r["key"]: r for r in rows}
    for r in first:                   # the finished runs were not run again
        assert kept[r["key"]] == r
    assert len((out / "runs.jsonl").read_text().splitlines()) == 4
    assert not (out / ".wbc.lock").exists()


def test_an_address_without_a_cluster_is_refused_at_once(tmp_path, capsys):
    f = _write(tmp_path, "1")
    out = tmp_path / "out"
    t0 = time.monotonic()
    assert main(["sweep", str(f), "--out", str(out), "--address", "127.0.0.1:1"]) \
        == EXIT_BAD_INPUT
    assert time.monotonic() - t0 < 60                 # not Ray's minutes of retries
    err = capsys.readouterr().err
    assert "--address 127.0.0.1:1: no Ray cluster answers there" in err
    assert "ray start --head" in err
    assert not (out / "runs.jsonl").exists() and not (out / "sweep.json").exists()


def test_a_worker_that_imports_another_wbc_is_refused_before_any_run(tmp_path, capsys,
                                                                   monkeypatch):
    """Ray puts the driver's working directory first on its workers' path: a
    sweep started beside another checkout's ``wbc`` (here a copy with one line
    changed) would run that code in its workers.  It is refused, naming both
    folders, and no row of the other code is written."""
    import shutil

    from wbc.sweep import tasks

    other = tmp_path / "other"
    shutil.copytree(ROOT / "wbc", other / "wbc",
                    ignore=shutil.ignore_patterns("__pycache__", "build", "*.log"))
    for d in ("tasks", "robots"):
        shutil.copytree(ROOT / d, other / d)
    stages = other / "wbc" / "transport" / "stages.py"
    stages.write_text(stages.read_text() + "\n# a change\n")
    f = _write(tmp_path, "1")
    out = tmp_path / "out"
    monkeypatch.chdir(other)
    assert main(["sweep", str(f), "--out", str(out), "--workers", "1"]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert f"runs wbc from {other}" in err and f"not this driver's {ROOT}" in err
    assert tasks.code_id()["root"] == str(ROOT)
    assert not (out / "runs.jsonl").exists() or not read_rows(out)
