"""``--view`` and ``--record`` on the command line."""

from __future__ import annotations

import json
import time

from wbc.cli import EXIT_BAD_INPUT, EXIT_OK, main


def test_an_experiment_with_a_live_view_and_a_replay(tmp_path, capsys):
    out = tmp_path / "obstacle"
    replay = out / "replay.html"
    assert main(["experiment", "obstacle", "--seed", "1", "--out", str(out),
                 "--view", "--record", str(replay)]) == EXIT_OK
    cap = capsys.readouterr()
    assert "live view at http://127.0.0.1:" in cap.err
    assert f"replay:  {replay}" in cap.out.splitlines()[-1]   # after the summary
    assert "warning" not in cap.err
    page = replay.read_text()
    data = json.loads(page.split("var WBC = ", 1)[1].split(";\n", 1)[0])
    assert [r["label"] for r in data["runs"]] == ["obstacle, partner 1"]   # no teaching
    assert data["duration"] > 5.0
    assert json.loads((out / "metrics.json").read_text())["experiment"] == "obstacle"


def test_a_bad_record_name_is_refused_before_the_run(tmp_path, capsys):
    t0 = time.perf_counter()
    assert main(["experiment", "obstacle", "--out", str(tmp_path / "o"),
                 "--record", str(tmp_path / "replay.png")]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "ending in .html" in err
    assert time.perf_counter() - t0 < 10 and not (tmp_path / "o" / "metrics.json").exists()


def test_an_unreachable_view_server_is_one_line(tmp_path, capsys):
    assert main(["run", "--out", str(tmp_path / "r"), "--view", "tcp://127.0.0.1:9"]) \
        == EXIT_BAD_INPUT
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert "tcp://127.0.0.1:9 did not answer" in err and "meshcat-server" in err
