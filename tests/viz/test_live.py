"""The live view: it draws, and it never makes the control loop wait."""

from __future__ import annotations

import os
import signal
import statistics
import time

import pytest

from tests.viz.conftest import make_carry
from wbc.transport.loop import Observer
from wbc.viz.feed import Watch
from wbc.viz.live import LiveView
from wbc.viz.server import ViewerError
from wbc.viz.window import ZmqWindow


@pytest.fixture()
def view(robot_model):
    v = LiveView(robot_model)
    yield v
    v.close()


def _scene_paths(view) -> str:
    win = ZmqWindow(view.zmq_url, timeout=10.0)
    try:
        return win.request("get_scene")
    finally:
        win.close()


def test_the_live_view_draws_a_carry(view):
    assert view.url.startswith("http://127.0.0.1:")
    world, ctrl = make_carry()
    Watch([view]).attach(ctrl, world)
    ctrl.run(3.0)
    world.close()
    assert view.flush(timeout=20.0)
    assert view.error is None
    assert view.frames_sent >= 1 and view.frames_shown >= 1
    page = _scene_paths(view)             # what a browser connecting now would be sent
    assert "MeshCat.Viewer" in page and len(page) > 1e6


def test_a_frozen_server_never_makes_the_loop_wait(robot_model):
    view = LiveView(robot_model, timeout=1.0)
    try:
        assert view.flush(timeout=20.0)                # the drawer is up
        os.kill(view.server.proc.pid, signal.SIGSTOP)  # the server stops answering
        world, ctrl = make_carry()
        feed = Watch([view]).feed(ctrl, world)
        costs = []

        class Timed(Observer):                   # the feed, timed
            def run_started(self, ctrl, n: int) -> None:
                feed.run_started(ctrl, n)

            def tick_done(self, ctrl, tick) -> None:
                t0 = time.perf_counter()
                feed.tick_done(ctrl, tick)
                costs.append(time.perf_counter() - t0)

        ctrl.observe(Timed())
        t0 = time.perf_counter()
        ctrl.run(3.0)
        wall = time.perf_counter() - t0
        world.close()
        assert view.frames_sent > 5              # it kept handing frames over
        assert max(costs) < 0.05 and statistics.median(costs) < 1e-3
        assert wall < 30.0                       # no tick waited for the server
        view.flush(timeout=5.0)
        assert "did not answer" in (view.error or "")  # and the view says why it stopped
        assert not view.wants(10.0)
    finally:
        os.kill(view.server.proc.pid, signal.SIGCONT)
        view.close()


def test_an_unreachable_server_is_one_clear_error(robot_model):
    t0 = time.perf_counter()
    with pytest.raises(ViewerError, match="did not answer.*meshcat-server"):
        LiveView(robot_model, zmq_url="tcp://127.0.0.1:9", timeout=0.5)
    assert time.perf_counter() - t0 < 5.0


def test_the_view_can_draw_from_a_thread(drawing):
    view = LiveView(drawing, process=False)
    try:
        world, ctrl = make_carry(obstacles=False)
        Watch([view]).attach(ctrl, world)
        ctrl.run(1.5)
        world.close()
        assert view.flush(timeout=20.0)
        assert view.error is None and view.frames_shown >= 1
    finally:
        view.close()
    assert not view.server.running
