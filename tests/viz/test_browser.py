"""The pages in a real browser: headless Chromium draws the robot (not a blank canvas).

Each test loads a page, takes a screenshot and counts the robot's pixels:
Baxter's links are dark red and nothing else in the scene is, so a blank
canvas, a page without WebGL or a live page that got nothing from its server
has none.  Skipped when chromium is not installed (tools/browser-deps.sh).
"""

from __future__ import annotations

import pytest

from tests.viz.conftest import make_carry
from wbc.viz.browser import BrowserError, pixel_stats, screenshot
from wbc.viz.feed import Watch
from wbc.viz.live import LiveView

#: a drawn Baxter covers ~2-3 % of a 1024 x 768 shot from the default camera
MIN_ROBOT_PIXELS = 5000


def _shot(url: str, path, yellow: tuple[int, int] = (-1, 10**9), **kw):
    """A shot once the page shows the robot with more than ``yellow[0]`` and
    fewer than ``yellow[1]`` elbow pixels (by default any number, none too),
    within 90 s of wall clock (a loaded 2-core machine takes ~20 s for the live
    page, a quiet one ~4 s).  (The default was (0, ...): at least one yellow
    pixel, which the replay's page has only while it plays the obstacle's pass;
    loaded later, it shows the end, β = 1, and the test timed out on a drawn
    robot.)"""
    def shows(png) -> bool:
        stats = pixel_stats(png)
        return stats.robot > MIN_ROBOT_PIXELS and yellow[0] < stats.yellow < yellow[1]

    return pixel_stats(screenshot(url, path, shows, timeout=90.0, **kw))


def test_the_live_page_draws_the_robot(chromium, robot_model, tmp_path):
    view = LiveView(robot_model)
    try:
        world, ctrl = make_carry()
        Watch([view]).attach(ctrl, world)
        ctrl.run(4.5)                      # the forearm is near
        world.close()
        assert view.flush(timeout=20.0) and view.error is None
        stats = _shot(view.url, tmp_path / "live.png", yellow=(200, 10**9))
        assert stats.robot > MIN_ROBOT_PIXELS, stats
        assert stats.yellow > 200, stats               # β < 1: the elbow turned yellow
    finally:
        view.close()


def test_the_recorded_replay_draws_the_robot_offline(chromium, recording, tmp_path):
    _, page = recording
    # the animation plays: at 0.5 s the elbow has its own colour, at 4.5 s (obstacle
    # near, β low) it is yellow
    start = _shot(page.resolve().as_uri() + "#t=0.5", tmp_path / "start.png", (-1, 100),
                  offline=True)
    near = _shot(page.resolve().as_uri() + "#t=4.5", tmp_path / "near.png", (200, 10**9),
                 offline=True)
    assert start.robot > MIN_ROBOT_PIXELS and near.robot > MIN_ROBOT_PIXELS, (start, near)
    assert start.yellow < 100 < 200 < near.yellow, (start, near)


def test_the_live_page_gets_the_replay_at_the_end(chromium, robot_model, recording, tmp_path):
    rec, _ = recording
    view = LiveView(robot_model)
    try:
        assert view.replay(rec)
        stats = _shot(view.url, tmp_path / "replayed.png")             # 3 MB to load
        assert stats.robot > MIN_ROBOT_PIXELS, stats
    finally:
        view.close()


def test_a_blank_page_has_no_robot_and_never_shows_one(chromium, tmp_path):
    blank = tmp_path / "blank.html"
    blank.write_text("<!DOCTYPE html><html><body style='background:#eef'></body></html>")
    seen = []

    def shows_robot(png) -> bool:
        seen.append(pixel_stats(png))
        return seen[-1].robot > 0

    with pytest.raises(BrowserError, match=r"did not show what was asked within 6 s"):
        screenshot(blank.as_uri(), tmp_path / "blank.png", shows_robot, timeout=6.0, every=0.2)
    assert seen and all(s.robot == 0 and s.yellow == 0 for s in seen), seen
    assert (tmp_path / "blank.png").is_file()                  # the last shot is kept


def _fake_browser(tmp_path, answers: bool):
    """A stand-in for chromium that starts a child and never answers on its
    DevTools pipe (``answers=False``), or exits at once (``answers=True``: it
    closes the pipe)."""
    exe = tmp_path / "fake-chromium"
    hang = f"sleep 300 & echo $! > {tmp_path / 'child'}; sleep 300"
    exe.write_text(f"#!/bin/sh\n{'exit 7' if answers else hang}\n")
    exe.chmod(0o755)
    return exe


def test_a_browser_that_never_answers_is_killed_and_a_clear_error(tmp_path, monkeypatch):
    import os
    import time

    monkeypatch.setenv("WBC_CHROMIUM", str(_fake_browser(tmp_path, answers=False)))
    t0 = time.monotonic()
    with pytest.raises(BrowserError, match=r"within 1 s \(chromium did not answer Target"):
        screenshot("http://127.0.0.1:1/", tmp_path / "out.png", timeout=1.0)
    assert time.monotonic() - t0 < 5.0
    child = int((tmp_path / "child").read_text().split()[0])
    # its whole group was sent SIGKILL: the child is gone, or a zombie not yet
    # reaped, once the kernel has run it to its exit (on a loaded machine it may
    # still show R for a moment)
    status = f"/proc/{child}/status"
    state = "gone"
    end = time.monotonic() + 3.0
    while os.path.exists(status) and time.monotonic() < end:
        try:
            state = next(ln for ln in open(status) if ln.startswith("State:"))
        except (FileNotFoundError, ProcessLookupError, StopIteration):
            state = "gone"
            break
        if "Z" in state or "X" in state:
            break
        time.sleep(0.01)
    if not os.path.exists(status):
        state = "gone"
    assert state == "gone" or "Z" in state or "X" in state, state


def test_a_browser_that_exits_is_a_clear_error(tmp_path, monkeypatch):
    monkeypatch.setenv("WBC_CHROMIUM", str(_fake_browser(tmp_path, answers=True)))
    with pytest.raises(BrowserError, match=r"chromium exited"):
        screenshot("http://127.0.0.1:1/", tmp_path / "out.png", timeout=10.0)
