"""Results folders (wbc.outdir): a lock, another run's results refused or
cleared with --force, atomic writes (issue 16, "results are safe")."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from wbc.errors import WbcError
from wbc.outdir import LOCK_NAME, FolderInUse, FolderLock, open_results, write_json, write_text


def test_a_folder_in_use_is_refused_and_names_who_holds_it(tmp_path):
    code = ("import sys, time; from wbc.outdir import FolderLock; "
            f"FolderLock({str(tmp_path)!r}, 'wbc experiment x').acquire(); "
            "print('held', flush=True); time.sleep(60)")
    holder = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        with pytest.raises(FolderInUse) as exc:
            with open_results(tmp_path, "wbc experiment y"):
                pass
        assert f"pid {holder.pid}" in str(exc.value) and "wbc experiment x" in str(exc.value)
    finally:
        holder.kill()
        holder.wait()
    # the holder died without releasing: its lock is stale, taken over and said so
    with open_results(tmp_path, "wbc experiment y"):
        assert json.loads((tmp_path / LOCK_NAME).read_text())["pid"] == os.getpid()
    assert not (tmp_path / LOCK_NAME).exists()                  # released on exit


def test_a_stale_lock_file_is_taken_over_with_a_note(tmp_path, capsys):
    (tmp_path / LOCK_NAME).write_text(json.dumps({"pid": 999999, "command": "wbc sweep s",
                                                  "since": "2026-01-01T00:00:00"}))
    with open_results(tmp_path, "wbc sweep t", label="wbc sweep"):
        pass
    err = capsys.readouterr().err
    assert "did not finish" in err and "pid 999999" in err and "wbc sweep s" in err
    assert not (tmp_path / LOCK_NAME).exists()


def test_the_lock_is_released_when_the_run_fails(tmp_path):
    with pytest.raises(RuntimeError), open_results(tmp_path, "wbc experiment"):
        raise RuntimeError("boom")
    lock = FolderLock(tmp_path, "again").acquire()            # free again
    lock.release()


def test_another_runs_results_are_refused_or_cleared_with_force(tmp_path, capsys):
    (tmp_path / "metrics.json").write_text("{}")
    (tmp_path / "force.png").write_bytes(b"png")
    (tmp_path / "demos").mkdir()
    (tmp_path / "demos" / "demo_0.csv").write_text("t\n")
    (tmp_path / "my_notes.txt").write_text("mine")
    with pytest.raises(WbcError, match="holds the results of another run.*--force"):
        with open_results(tmp_path, "wbc experiment"):
            pass
    assert (tmp_path / "metrics.json").exists()                 # refused: nothing touched
    with open_results(tmp_path, "wbc experiment", force=True):
        assert not (tmp_path / "metrics.json").exists() and not (tmp_path / "demos").exists()
        assert not (tmp_path / "force.png").exists()
    assert (tmp_path / "my_notes.txt").read_text() == "mine"   # not wbc's: kept
    assert "--force: removed" in capsys.readouterr().err
    with open_results(tmp_path, "wbc sweep", resume=True):      # resume keeps them
        pass


def test_an_atomic_write_leaves_the_old_file_when_it_fails(tmp_path, monkeypatch):
    p = write_json(tmp_path / "metrics.json", {"a": 1})

    def fail(*a):
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", fail)
    with pytest.raises(OSError):
        write_text(p, "half")
    assert json.loads(p.read_text()) == {"a": 1}
    assert sorted(x.name for x in tmp_path.iterdir()) == ["metrics.json"]   # no temp left


def test_a_file_as_out_is_refused(tmp_path):
    f = tmp_path / "f"
    f.write_text("x")
    with pytest.raises(WbcError, match="is a file"):
        with open_results(f, "wbc experiment"):
            pass
