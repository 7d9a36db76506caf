"""The pages in a real browser: headless Chromium draws the robot (not a blank canvas).

Each test loads a page, takes a screenshot and counts the robot's pixels:
Baxter's links are dark red and nothing else in the scene is, so a blank
canvas, a page without WebGL or a live page that got nothing from its server
has none.  Skipped when chromium is not installed (tools/browser-deps.sh).
"""

from __future__ import annotations

import pytest

from tests.viz.conftest import make_carry
from wbc.viz.browser import pixel_stats, screenshot
from wbc.viz.feed import Watch
from wbc.viz.live import LiveView

#: a drawn Baxter covers ~2-3 % of a 1024 x 768 shot from the default camera
MIN_ROBOT_PIXELS = 5000


def _shot(url: str, path, budget_ms: int = 4000, **kw):
    stats = pixel_stats(screenshot(url, path, budget_ms=budget_ms, **kw))
    if stats.robot < MIN_ROBOT_PIXELS:                 # a slow start: once more, longer
        stats = pixel_stats(screenshot(url, path, budget_ms=2 * budget_ms + 4000, **kw))
    return stats


def test_the_live_page_draws_the_robot(chromium, robot_model, tmp_path):
    view = LiveView(robot_model)
    try:
        world, ctrl = make_carry()
        Watch([view]).attach(ctrl, world)
        ctrl.run(4.5)                      # the forearm is near
        world.close()
        assert view.flush(timeout=20.0) and view.error is None
        stats = _shot(view.url, tmp_path / "live.png")
        assert stats.robot > MIN_ROBOT_PIXELS, stats
        assert stats.yellow > 200, stats               # β < 1: the elbow turned yellow
    finally:
        view.close()


def test_the_recorded_replay_draws_the_robot_offline(chromium, recording, tmp_path):
    _, page = recording
    start = _shot(page.resolve().as_uri() + "#t=0.5", tmp_path / "start.png", offline=True)
    near = _shot(page.resolve().as_uri() + "#t=4.5", tmp_path / "near.png", offline=True)
    assert start.robot > MIN_ROBOT_PIXELS and near.robot > MIN_ROBOT_PIXELS, (start, near)
    # the animation plays: at 0.5 s the elbow has its own colour, at 4.5 s (obstacle
    # near, β low) it is yellow
    assert start.yellow < 100 < 200 < near.yellow, (start, near)


def test_the_live_page_gets_the_replay_at_the_end(chromium, robot_model, recording, tmp_path):
    rec, _ = recording
    view = LiveView(robot_model)
    try:
        assert view.replay(rec)
        stats = _shot(view.url, tmp_path / "replayed.png", budget_ms=8000)   # 3 MB to load
        assert stats.robot > MIN_ROBOT_PIXELS, stats
    finally:
        view.close()


def test_a_blank_page_has_no_robot(chromium, tmp_path):
    blank = tmp_path / "blank.html"
    blank.write_text("<!DOCTYPE html><html><body style='background:#eef'></body></html>")
    stats = pixel_stats(screenshot(blank.as_uri(), tmp_path / "blank.png", budget_ms=500))
    assert stats.robot == 0 and stats.yellow == 0


def _fake_browser(tmp_path, hangs: int):
    """A stand-in for chromium: its first ``hangs`` launches start a child and
    sleep (a virtual-time budget that never runs out); the next writes the shot."""
    count = tmp_path / "launches"
    exe = tmp_path / "fake-chromium"
    exe.write_text(f"""#!/bin/sh
n=$(cat {count} 2>/dev/null || echo 0); n=$((n + 1)); echo $n > {count}
if [ $n -le {hangs} ]; then sleep 300 & echo $! >> {tmp_path / 'children'}; sleep 300; fi
for a in "$@"; do
  case $a in --screenshot=*) cp {tmp_path / 'shot.png'} "${{a#--screenshot=}}";; esac
done
""")
    exe.chmod(0o755)
    from PIL import Image

    Image.new("RGB", (8, 8), (140, 20, 20)).save(tmp_path / "shot.png")
    return exe, count


def test_a_launch_that_hangs_is_killed_and_tried_again(tmp_path, monkeypatch):
    import os

    exe, count = _fake_browser(tmp_path, hangs=1)
    monkeypatch.setenv("WBC_CHROMIUM", str(exe))
    out = screenshot("http://127.0.0.1:1/", tmp_path / "out.png", timeout=1.0, attempts=2)
    assert out.is_file() and count.read_text().strip() == "2"
    assert pixel_stats(out).robot == 64                        # the second launch's shot
    child = int((tmp_path / "children").read_text().split()[0])
    status = f"/proc/{child}/status"                           # its whole group was killed:
    if os.path.exists(status):                                # gone, or a zombie not yet reaped
        state = next(ln for ln in open(status) if ln.startswith("State:"))
        assert "Z" in state, state


def test_a_browser_that_always_hangs_is_a_clear_error(tmp_path, monkeypatch):
    from wbc.viz.browser import BrowserError

    exe, count = _fake_browser(tmp_path, hangs=9)
    monkeypatch.setenv("WBC_CHROMIUM", str(exe))
    with pytest.raises(BrowserError, match=r"within 0.5 s, 2 times"):
        screenshot("http://127.0.0.1:1/", tmp_path / "out.png", timeout=0.5, attempts=2)
    assert count.read_text().strip() == "2"
