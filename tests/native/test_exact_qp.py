"""The levels' exact solve (``src/hierarchy.hpp``: ``active_set_qp``): a level
below the first with at least ``EXACT_QP_MIN_VARS`` free variables whose
limits bind is solved by an active set instead of proxsuite.  Checked against
the KKT conditions computed here (an independent certificate of the optimum)
and against proxsuite at a tight tolerance; on the whole body, against the
native engine with it off (proxsuite, as the reference)."""

from __future__ import annotations

import numpy as np
import pytest

import wbc.native as native
from tests.native.kkt import kkt_residual
from wbc.stack import load_stack


def _random_qp(rng, m, p):
    A = rng.normal(size=(m, m))
    H = A @ A.T + 1e-2 * np.eye(m)
    g = rng.normal(size=m) * 5.0
    R = rng.normal(size=(p, m))
    lo = -rng.uniform(0.05, 1.0, p)
    up = rng.uniform(0.05, 1.0, p)
    lo[rng.random(p) < 0.1] = -np.inf
    return H, g, R, lo, up


@pytest.mark.parametrize("seed", range(6))
def test_exact_qp_is_the_optimum(seed):
    import proxsuite

    rng = np.random.default_rng(seed)
    solved = 0
    for _ in range(40):
        m = int(rng.integers(8, 25))
        H, g, R, lo, up = _random_qp(rng, m, int(rng.integers(m, 3 * m)))
        z = native._ext.exact_qp(H, g, R, lo, up)
        if z is None:      # (gave up: the engine then runs proxsuite)
            continue
        solved += 1
        viol, stat, sign, _ = kkt_residual(H, g, R, lo, up, z)
        scale = 1.0 + float(np.max(np.abs(g)))
        assert viol < 1e-10 and stat < 1e-8 * scale and sign > -1e-8 * scale, (viol, stat, sign)
        qp = proxsuite.proxqp.dense.QP(m, 0, R.shape[0], False)
        qp.settings.eps_abs = 1e-12
        qp.settings.max_iter = 10000
        qp.settings.verbose = False
        qp.init(H, g, None, None, R, np.where(np.isfinite(lo), lo, -1e20),
                np.where(np.isfinite(up), up, 1e20))
        qp.solve()
        assert np.max(np.abs(qp.results.x - z)) < 1e-6
    assert solved >= 30


def test_unconstrained_optimum_inside_is_returned_as_is():
    rng = np.random.default_rng(9)
    H, g, R, lo, up = _random_qp(rng, 10, 20)
    z0 = np.linalg.solve(H, -g)
    lo, up = R @ z0 - 1.0, R @ z0 + 1.0
    np.testing.assert_allclose(native._ext.exact_qp(H, g, R, lo, up), z0, atol=1e-12)


def test_whole_body_exact_against_a_tight_reference(root):
    """tasks/humanoid.yaml with its limits binding: the exact levels against the
    Python reference with proxsuite at eps_abs 1e-12 (near its exact optimum):
    closer to it than the native engine with the exact levels off (proxsuite at
    the stacks' 1e-9, as the default reference: its answers stop up to ~1e-2
    rad/s short of the optimum here, with a higher objective), inside the
    limits, never a NaN; the exact solve did run."""
    from wbc.qp.hierarchy import HierarchicalSolver

    path = root / "tasks" / "humanoid.yaml"
    ref, b, c = load_stack(path), load_stack(path), load_stack(path)
    ref.solver = HierarchicalSolver(ref.robot.nv, "proxsuite", eps_abs=1e-12, max_iter=20000)
    ref.use_engine("python")
    c._native._eng.set_exact_qp(0)
    rng = np.random.default_rng(38)
    d_exact, d_prox = [], []
    for _ in range(40):
        q = ref.robot.random_configuration(rng, 0.95)
        t = rng.normal(0.0, 0.3, 3) + [0.5, -0.3, 0.6]
        for s in (ref, b, c):
            s.task("hand").set_target(t)
        ref.solver.reset()
        b._native.reset()
        c._native.reset()
        cr, cb, cc = ref.step(q), b.step(q), c.step(q)
        assert cb.ok and np.all(np.isfinite(cb.q_dot))
        assert np.all(np.abs(cb.q_dot) <= b.robot.limits.v_max + 1e-9)
        if ref.solver.info.skipped or b._native.skipped or c._native.skipped:
            continue
        d_exact.append(float(np.max(np.abs(cr.q_dot - cb.q_dot))))
        d_prox.append(float(np.max(np.abs(cr.q_dot - cc.q_dot))))
    assert b._native._eng.exact_solves > 0 and c._native._eng.exact_solves == 0
    d_exact, d_prox = np.array(d_exact), np.array(d_prox)
    assert len(d_exact) >= 20
    assert np.median(d_exact) < 1e-7 and np.max(d_exact) < 1e-3, (np.median(d_exact),
                                                                  np.max(d_exact))
    assert np.median(d_exact) < np.median(d_prox) and np.max(d_exact) < np.max(d_prox)


def test_whole_body_first_level_exact_against_a_tight_reference():
    """The feet alone (a first level of two 6-D blocks, the QR form) with targets
    a few cm and 0.1-0.3 rad away, so that its closed-form point leaves the
    joint limits' box: the native engine solves that level's QP exactly (the
    active set on H's row-space form), the reference with proxsuite at eps_abs
    1e-12.  Closer to it than the native engine with the exact levels off
    (proxsuite at the stacks' 1e-9, the default reference), inside the limits,
    never a NaN; the exact first level did run."""
    import pinocchio as pin

    from wbc.bench import wholebody as wb
    from wbc.limits import JointPositionLimit, JointVelocityLimit
    from wbc.qp.hierarchy import HierarchicalSolver
    from wbc.stack import Stack
    from wbc.tasks import PoseTask

    pb = wb.problem(1)
    robot = pb.robot

    def feet_stack(engine: str):
        feet = [PoseTask(robot, f, gain=1.0 / wb.DT, name=f) for f in wb.FEET]
        return Stack(robot, [feet], [JointPositionLimit(robot), JointVelocityLimit(robot)],
                     dt=wb.DT, engine=engine), feet

    (ref, fr), (b, fb), (c, fc) = feet_stack("python"), feet_stack("native"), \
        feet_stack("native")
    ref.solver = HierarchicalSolver(robot.nv, "proxsuite", eps_abs=1e-12, max_iter=20000)
    ref.use_engine("python")
    c._native._eng.set_exact_qp(0)
    rng = np.random.default_rng(41)
    q0 = robot.neutral()
    lo, hi = robot.limits.q_min[6:] + 1e-3, robot.limits.q_max[6:] - 1e-3
    d_exact, d_prox = [], []
    for _ in range(40):
        q = q0.copy()
        q[7:] = np.clip(q0[7:] + rng.normal(0.0, 0.1, len(q0) - 7), lo, hi)
        for i, T in enumerate(pb.feet):
            Td = T * pin.exp6(rng.normal(0.0, [0.03] * 3 + [0.15] * 3))
            for feet in (fr, fb, fc):
                feet[i].set_target(Td)
        ref.solver.reset()
        b._native.reset()
        c._native.reset()
        cr, cb, cc = ref.step(q), b.step(q), c.step(q)
        assert cb.ok and np.all(np.isfinite(cb.q_dot))
        assert np.all(np.abs(cb.q_dot) <= robot.limits.v_max + 1e-9)
        if ref.solver.info.skipped or b._native.skipped or c._native.skipped:
            continue
        d_exact.append(float(np.max(np.abs(cr.q_dot - cb.q_dot))))
        d_prox.append(float(np.max(np.abs(cr.q_dot - cc.q_dot))))
    assert b._native._eng.exact_solves >= 20 and c._native._eng.exact_solves == 0
    d_exact, d_prox = np.array(d_exact), np.array(d_prox)
    assert len(d_exact) >= 20
    assert np.median(d_exact) < 1e-7 and np.max(d_exact) < 1e-4, (np.median(d_exact),
                                                                  np.max(d_exact))
    assert np.median(d_exact) <= np.median(d_prox) and np.max(d_exact) < np.max(d_prox), (
        np.median(d_exact), np.max(d_exact), np.median(d_prox), np.max(d_prox))
