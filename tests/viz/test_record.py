"""The replay: a self-contained page with the run as a meshcat animation."""

from __future__ import annotations

import base64
import json
import re

import pytest
import umsgpack

from wbc.errors import WbcError
from wbc.viz.record import Recorder, check_html_path
from wbc.viz.scene import ROOT


def _commands(page: str) -> list[dict]:
    block = page.split("var cmds = [", 1)[1].split("];", 1)[0]
    return [umsgpack.unpackb(base64.b64decode(s)) for s in re.findall(r'"([A-Za-z0-9+/=]+)"',
                                                                       block)]


def test_the_replay_is_one_self_contained_page(recording):
    rec, path = recording
    page = path.read_text(encoding="utf-8")
    assert page.startswith("<!DOCTYPE html>") and "MeshCat.Viewer" in page
    # nothing is fetched: no external script, style, image or address
    assert not re.search(r"<script[^>]+src=|<link\b|<img\b|@import|url\((?!data:)", page)
    assert set(re.findall(r"https?://[^\s\"'<>)]+", page)) <= {"http://www.w3.org/1999/xhtml"}
    assert "file://" not in page
    assert 0.3e6 < path.stat().st_size < 12e6
    data = json.loads(page.split("var WBC = ", 1)[1].split(";\n", 1)[0])
    assert [r["label"] for r in data["runs"]] == ["test carry"]
    assert data["duration"] == pytest.approx(6.0, abs=0.1)
    assert len(data["frames"]["tau"]) == rec.n_frames >= 100        # 20 per simulated s
    assert min(x for x in data["frames"]["beta"] if x is not None) < 0.5   # the obstacle came


def test_the_animation_moves_the_arm_box_and_markers(recording):
    _, path = recording
    cmds = _commands(path.read_text(encoding="utf-8"))
    objects = {c["path"] for c in cmds if c["type"] == "set_object"}
    assert any(p.startswith(f"{ROOT}/robot/right_lower_elbow/") for p in objects)
    assert any(p.startswith(f"{ROOT}/bodies/box-") for p in objects)
    assert any(p.startswith(f"{ROOT}/bodies/partner_palm_left-") for p in objects)
    assert any(p.startswith(f"{ROOT}/bodies/obstacle/forearm-") for p in objects)
    assert f"{ROOT}/path/0" in objects
    anim = [c for c in cmds if c["type"] == "set_animation"]
    assert len(anim) == 1 and cmds[-1]["type"] == "set_animation"    # after the objects
    tracks = {a["path"]: {t["name"] for t in a["clip"]["tracks"]} for a in anim[0]["animations"]}
    assert {".position", ".quaternion"} <= tracks[f"{ROOT}/robot/right_lower_elbow"]
    assert ".position" in tracks[f"{ROOT}/force/head"]
    assert ".scale" in tracks[f"{ROOT}/closest/seg"]          # its length follows L
    assert any(".visible" in names for names in tracks.values())
    assert any(p.startswith(f"{ROOT}/robot/right_upper_elbow/") and p.endswith("/<object>")
               and ".material.color" in names for p, names in tracks.items())   # β
    static = f"{ROOT}/robot/torso"
    assert static not in tracks                       # what does not move has no track


def test_teaching_runs_are_left_out_unless_asked(drawing, tmp_path):
    from wbc.viz.snapshot import RunInfo, Snapshot

    rec = Recorder(drawing)
    rec.begin_run(RunInfo("demo 1", kind="teaching"))
    assert not rec.wants(0.0)
    with pytest.raises(WbcError, match="nothing was recorded"):
        rec.save(tmp_path / "empty.html")
    rec = Recorder(drawing, teaching=True, fps=10)
    rec.begin_run(RunInfo("demo 1", kind="teaching"))
    for k in range(30):
        t = k * 0.01
        if rec.wants(t):
            rec.show(Snapshot(t=t, q=drawing.q0))
    assert rec.n_frames == 3                           # 10 per simulated second
    assert rec.save(tmp_path / "demo.html").is_file()


def test_a_recording_must_be_an_html_file():
    with pytest.raises(WbcError, match=r"ending in \.html"):
        check_html_path("out/replay.png")
    assert check_html_path("out/replay.html").name == "replay.html"
