"""Obstacle motion between frames (wbc.perception.motion): 30 Hz frames, 100 Hz ticks.

The robot is one capsule; the obstacle a ball whose frames are what the
pipeline would give (its solid and a few visible points), with or without
measurement noise.  ``L`` shown at each tick is compared with the truth.
"""

from __future__ import annotations

import numpy as np
import pytest

from wbc.perception.motion import MotionFilter
from wbc.perception.pipeline import PerceptionResult
from wbc.perception.segment import Cluster
from wbc.perception.shape import Shape, shape_distances

ROBOT_A, ROBOT_B, ROBOT_R = np.zeros((1, 3)), np.array([[0.0, 0.0, 0.3]]), np.array([0.05])
RADIUS = 0.05
FRAME, TICK = 1.0 / 30.0, 0.01


def L_of(shapes) -> float:
    return float(shape_distances(ROBOT_A, ROBOT_B, ROBOT_R, shapes)[0].min())


def result(t: float, seq: int, centres, radius=RADIUS, ids=None) -> PerceptionResult:
    """A frame with one ball per centre: its solid and a ring of visible points."""
    clusters, shapes, pts, labels = [], [], [], []
    ids = list(range(len(centres))) if ids is None else ids
    for k, c in zip(ids, centres, strict=True):
        c = np.asarray(c, float)
        ring = c + radius * np.array([[1.0, 0, 0], [-1, 0, 0], [0, 0, 1], [0, 0, -1],
                                      [0, 1, 0]]) * 0.99
        clusters.append(Cluster(k, ring, 40, ring.mean(0), ring.min(0), ring.max(0)))
        shapes.append(Shape(k, "sphere", c, c.copy(), radius))
        pts.append(ring)
        labels.append(np.full(len(ring), k))
    order = np.argsort(ids)
    clusters = [clusters[i] for i in order]
    return PerceptionResult(t, seq, np.zeros(7), [], clusters, np.vstack(pts),
                            np.concatenate(labels), 0.02, {}, {}, shapes, np.zeros(3))


def run(path, t_end, noise=0.0, seed=0, mf=None):
    """Frames of a ball at ``path(t)`` every 1/30 s, ticks every 10 ms: (t, L shown,
    L held (the last frame as seen), L true) per tick."""
    rng = np.random.default_rng(seed)
    mf = mf or MotionFilter()
    out, last, seq, next_frame = [], None, 0, 0.0
    for k in range(int(round(t_end / TICK))):
        now = k * TICK
        if now >= next_frame - 1e-9:
            t_f = next_frame
            c = path(t_f) + rng.normal(0.0, noise, 3)
            last = result(t_f, seq, [c], RADIUS + rng.normal(0.0, 0.5 * noise))
            mf.update(last)
            seq += 1
            next_frame += FRAME
        shown = mf.predict(last, now)
        c_true = path(now)
        out.append((now, L_of(shown.shapes), L_of(last.shapes),
                    L_of([Shape(0, "sphere", c_true, c_true, RADIUS)])))
    return np.array(out)


def min_jerk(s):
    s = np.clip(s, 0.0, 1.0)
    return s ** 3 * (10 - 15 * s + 6 * s * s)


def approach_and_leave(t):
    """The scenario's forearm: 0.4 m closer in 1.5 s, at rest 1 s, away in 1.5 s."""
    far, near = np.array([0.0, 0.6, 0.15]), np.array([0.0, 0.2, 0.15])
    if t < 1.5:
        return far + (near - far) * min_jerk(t / 1.5)
    if t < 2.5:
        return near.copy()
    return near + (far - near) * min_jerk((t - 2.5) / 1.5)


def test_velocity_step_never_overshoots_above_the_truth_more_than_holding_frames():
    """Step response: at rest, then coming at 0.5 m/s, then stopping dead."""
    v = 0.5

    def path(t):
        y = 0.6 - v * min(max(t - 0.3, 0.0), 0.6)
        return np.array([0.0, y, 0.15])

    r = run(path, 1.5)
    t, shown, held, true = r.T
    over_shown, over_held = shown - true, held - true
    # holding frames lags by up to v / 30 Hz (what no estimator can know before
    # it sees the obstacle move); the tracker adds at most max_lag (1 cm) to
    # that, and once it has the speed (0.2 s), it is within 5 mm
    mf = MotionFilter()
    assert over_held.max() == pytest.approx(v * FRAME, rel=0.35)
    assert over_shown.max() <= over_held.max() + mf.max_lag + 1e-6
    moving = (t > 0.5) & (t < 0.9)
    assert np.abs(over_shown[moving]).max() < 0.005
    # when it stops dead the estimate runs ahead towards the robot (the safe
    # side), then settles within 2 mm in 0.3 s; upwards it overshoots < 2 mm
    after = t > 0.9
    assert over_shown[after].min() < -0.002
    assert over_shown[after].max() < 0.002
    assert np.abs(over_shown[t > 1.2]).max() < 0.002


def test_approach_and_leave_with_noise_is_smooth_and_errs_low():
    r = run(approach_and_leave, 4.0, noise=0.003, seed=1)
    t, shown, held, true = r.T
    near = true < 0.30                          # where the repulsion acts
    err_s, err_h = (shown - true)[near], (held - true)[near]
    # never more than 8 mm above the truth (3 mm of noise per frame), against
    # > 1.2 cm for holding frames
    assert err_s.max() < 0.008
    assert err_h.max() > 0.012
    # tick to tick it moves like the truth: not in 30 Hz steps
    jump_s = np.abs(np.diff(shown - true)[near[1:]])
    jump_h = np.abs(np.diff(held - true)[near[1:]])
    assert jump_s.max() < 0.007 and jump_s.max() < 0.5 * jump_h.max()
    assert np.sqrt(np.mean(err_s ** 2)) < np.sqrt(np.mean(err_h ** 2))


def test_tracks_follow_their_cluster_whatever_its_id_and_gate_new_ones():
    mf = MotionFilter(gate=0.15)
    a, b = np.array([0.0, 0.5, 0.1]), np.array([0.0, -0.5, 0.1])
    va, vb = np.array([0.0, -0.3, 0.0]), np.array([0.0, 0.0, 0.3])
    for i in range(10):
        t = i * FRAME
        # the pipeline numbers clusters by support: the ids swap from frame to frame
        ids = [0, 1] if i % 2 == 0 else [1, 0]
        mf.update(result(t, i, [a + va * t, b + vb * t], ids=ids))
    got = {k: tr.v for k, tr in mf.tracks.items()}
    ia, ib = (0, 1) if i % 2 == 0 else (1, 0)
    np.testing.assert_allclose(got[ia], va, atol=0.02)
    np.testing.assert_allclose(got[ib], vb, atol=0.02)
    # a cluster far from every prediction starts a new track, at rest
    mf.update(result(10 * FRAME, 10, [a + [0.5, 0.0, 0.0]]))
    tr = mf.tracks[0]
    assert tr.frames == 1 and np.all(tr.v == 0.0)
    # and is shown where it was seen
    shown = mf.predict(result(10 * FRAME, 10, [a + [0.5, 0.0, 0.0]]), 10 * FRAME + 0.02)
    np.testing.assert_allclose(shown.shapes[0].a, a + [0.5, 0.0, 0.0], atol=1e-9)


def test_prediction_is_capped_at_the_horizon():
    mf = MotionFilter(horizon=0.1, smooth=0.0)
    v = np.array([0.0, -0.5, 0.0])
    for i in range(8):
        r = result(i * FRAME, i, [np.array([0.0, 0.6, 0.1]) + v * i * FRAME])
        mf.update(r)
    t0 = 7 * FRAME
    c = [mf.predict(r, t0 + dt).shapes[0].a for dt in (0.0, 0.05, 0.1, 0.5)]   # in order
    np.testing.assert_allclose(c[1] - c[0], 0.05 * v, atol=2e-3)
    np.testing.assert_allclose(c[3], c[2], atol=1e-9)
