"""The pages in a real browser: headless Chromium draws the robot (not a blank canvas).

Each test loads a page, takes a screenshot and counts the robot's pixels:
Baxter's links are dark red and nothing else in the scene is, so a blank
canvas, a page without WebGL or a live page that got nothing from its server
has none.  Skipped when chromium is not installed (tools/browser-deps.sh).
"""

from __future__ import annotations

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
        ctrl.run(4.5, on_tick=Watch([view]).attach(ctrl, world))   # the forearm is near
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
