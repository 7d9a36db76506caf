"""The limits beyond the position and velocity boxes, native equal to Python:
the joint acceleration limit with braking (``tasks/carry.yaml``) and the
collision damper (its rows on the first level and in the levels below), at
β 0, between and 1, with the limits active and inactive; the same warnings
(relaxed acceleration bounds, joints beyond their position limits), the same
``relaxed`` and ``previous`` on the limit objects.

Every tick starts both engines cold (see test_avoid_equivalence): where a limit
binds on the first level, proxsuite's answer along the pose task's null
direction (curvature ε = 1e-10) carries rounding amplified beyond 1e-9 on a
few ticks, so those may differ up to 1e-6 (at most 2 % of them).
"""

from __future__ import annotations

import numpy as np
import pytest

from wbc.errors import NoSolutionFound
from wbc.limits import CollisionDamper, JointAccelerationLimit
from wbc.native.testing import (
    BOX_LIMITS,
    pairs_at,
    pairs_for,
    qp_ran,
    random_case,
    tick_both,
    twins,
)
from wbc.tasks.base import TickContext

TOL = 1e-9
QP_TOL = 1e-6

REGIMES = {"beta 0": (0.02, 0.09), "beta between": (0.12, 0.45), "beta 1": (0.52, 0.8)}


def _acc(stack) -> JointAccelerationLimit:
    return next(lim for lim in stack.limits if isinstance(lim, JointAccelerationLimit))


class Diffs:
    """Command differences, closed-form ticks apart from those where a QP ran."""

    def __init__(self) -> None:
        self.closed: list[float] = []
        self.qp: list[float] = []

    def add(self, a, ca, cb) -> None:
        (self.qp if qp_ran(a) else self.closed).append(float(np.max(np.abs(ca.q_dot - cb.q_dot))))

    def check(self) -> None:
        if self.closed:
            assert max(self.closed) < TOL, max(self.closed)
        if self.qp:
            qp = np.array(self.qp)
            assert qp.max() < QP_TOL, qp.max()
            assert np.mean(qp > TOL) <= 0.02, np.sort(qp)[-10:]


@pytest.fixture(scope="module")
def carry(request):
    return twins(request.config.rootpath / "tasks" / "carry.yaml")


@pytest.mark.parametrize("regime", list(REGIMES))
def test_acceleration_limit_sequences(carry, regime):
    """Ticks in sequence from rest, each engine centring its bound on its own
    previous command: far targets that the bound ramps towards (active), near
    ones (inactive), an obstacle at β 0, between or 1."""
    a, b = carry
    rng = np.random.default_rng([3, len(regime)])
    for s in (a, b):
        _acc(s).reset()
    diffs, active = Diffs(), 0
    for k in range(120):
        far = k % 3 != 0
        case = random_case(rng, a, outside=-0.05, target_step=0.15 if far else 0.002)
        pairs = pairs_at(a, case.q, rng.uniform(*REGIMES[regime], 2), rng)
        prev = _acc(a).previous.copy()
        ca, cb = tick_both(a, b, case, pairs, cold=True)
        assert ca.ok and cb.ok and ca.beta == cb.beta
        assert ca.warnings == cb.warnings and _acc(a).relaxed == _acc(b).relaxed
        diffs.add(a, ca, cb)
        np.testing.assert_allclose(_acc(b).previous, cb.q_dot, atol=0, rtol=0)
        step = _acc(a).a_max * a.dt
        active += bool(np.any(np.isclose(np.abs(ca.q_dot - prev), step, atol=1e-9)))
    diffs.check()
    assert active > 30, active
    if regime == "beta 0":
        assert ca.beta == 0.0
    elif regime == "beta 1":
        assert ca.beta == 1.0


def _under_a_running_self_motion(a, b, rng, rows, moving: bool) -> None:
    """30 ticks, each from a previous command that meets the first level's rows
    (``rows(case)``: their ``A`` and ``b``, the targets set on both stacks) plus
    1.2 rad/s at its largest joint along their free direction, no obstacle: the
    level's rows met exactly by both engines (the first level's curvature
    centred on the box: wbc/qp/hierarchy.py, "Free directions"; centred on 0
    the level gave up ~0.1 m/s of its task), native equal to Python.  Joints
    where the rows' singular values are all >= 0.1 (the near-singular damping
    trades the task by design)."""
    from wbc.qp.hierarchy import null_space

    diffs, n = Diffs(), 0
    while n < 30:
        case = random_case(rng, a, outside=-0.2, target_step=0.002, moving=moving)
        a.robot.update(case.q)
        A, rhs = rows(case)
        if np.linalg.svd(A, compute_uv=False)[-1] < 0.1:
            continue
        N = null_space(A, 1e-9)[:, 0]
        prev = np.linalg.pinv(A) @ rhs + 1.2 * rng.choice([-1.0, 1.0]) * N / np.max(np.abs(N))
        for s in (a, b):
            _acc(s).command_sent(prev)
        a.solver.reset()
        b._native.reset()
        ca, cb = a.step(case.q), b.step(case.q)
        assert ca.ok and cb.ok and not _acc(a).relaxed
        assert a.solver.info.residuals[0] < 1e-8, a.solver.info.residuals
        assert np.linalg.norm(A @ cb.q_dot - rhs) < 1e-8      # (the compiled engine's own)
        diffs.add(a, ca, cb)
        n += 1
    diffs.check()


def test_a_running_self_motion_leaves_the_pose_level_exact(carry):
    """The carry's stack: the EE pose task on the first level
    (:func:`_under_a_running_self_motion`)."""
    a, b = carry

    def rows(case):
        for s in (a, b):
            s.pose.set_target(case.target, case.velocity)
        return a.pose.compute_rows(a.robot)

    _under_a_running_self_motion(a, b, np.random.default_rng(8), rows, moving=True)


#: level 1 of two tasks, the EE position and orientation (6 rows, 7 joints: the
#: compiled engine's closed form for several blocks), under an acceleration limit
SPLIT_POSE = """
robot: ROBOT
dt: 0.01
levels:
  - tasks:
      - type: position
        name: position
      - type: orientation
        name: orientation
  - tasks:
      - type: posture
        joints: [right_s1, right_e1, right_w1]
constraints:
  - type: joint_position
  - type: joint_velocity
  - type: joint_acceleration
    a_max: 8.0
"""


def test_a_running_self_motion_leaves_a_two_task_first_level_exact(stack_yaml):
    """The pose split into a position and an orientation task on the first level
    (the compiled engine's path for a level of several blocks;
    :func:`_under_a_running_self_motion`)."""
    a, b = twins(stack_yaml(SPLIT_POSE))
    assert b.engine == "native"

    def rows(case):
        for s in (a, b):
            s.task("position").set_target(case.target.translation)
            s.task("orientation").set_target(case.target.rotation)
        parts = [a.task(name).compute_rows(a.robot) for name in ("position", "orientation")]
        return np.vstack([A for A, _ in parts]), np.concatenate([r for _, r in parts])

    _under_a_running_self_motion(a, b, np.random.default_rng(9), rows, moving=False)


def test_acceleration_limit_relaxed_and_braking(carry):
    """Previous commands the position and velocity limits no longer allow, and
    joints at their limits at speed (braking): the same box, the same relaxed
    joints and warnings."""
    a, b = carry
    rng = np.random.default_rng(4)
    robot = a.robot
    diffs, relaxed, beyond = Diffs(), 0, 0
    for _ in range(150):
        case = random_case(rng, a, outside=0.03, target_step=0.05)
        prev = rng.uniform(-1.5, 1.5, robot.nv) * robot.limits.v_max
        for s in (a, b):
            _acc(s).command_sent(prev)
        ca, cb = tick_both(a, b, case, [], cold=True)
        assert ca.ok and cb.ok
        assert ca.warnings == cb.warnings
        assert _acc(a).relaxed == _acc(b).relaxed
        relaxed += bool(_acc(a).relaxed)
        beyond += any("beyond its position limit" in w for w in ca.warnings)
        diffs.add(a, ca, cb)
    diffs.check()
    assert relaxed > 30 and beyond > 5, (relaxed, beyond)


def test_acceleration_limit_rollout_equal(carry):
    """A closed loop, each engine integrating its own commands (A30): they stay
    together while the bound ramps every joint."""
    a, b = carry
    rng = np.random.default_rng(5)
    case = random_case(rng, a, outside=-0.2, moving=False, target_step=0.1)
    qa = qb = case.q.copy()
    for s in (a, b):
        _acc(s).reset()
        s.pose.set_target(case.target)
    for _ in range(100):
        ca, cb = a.step(qa), b.step(qb)
        assert ca.ok and cb.ok
        qa, qb = ca.q_target, cb.q_target
    assert np.max(np.abs(qa - qb)) < 1e-8


DAMPED = """
robot: ROBOT
levels:
  - tasks:
      - type: {top}
  - tasks:
      - type: repulsion
        weight: 1 - beta
        L_max: 0.5
      - type: posture
        weight: beta
""" + BOX_LIMITS + """  - type: collision_damper
    L_influence: 0.3
    L_security: 0.03
    xi: {xi}
"""


def _damper_binds(stack, case, pairs, q_dot) -> bool:
    lim = next(x for x in stack.limits if isinstance(x, CollisionDamper))
    stack.robot.update(case.q)
    rows = lim.rows(stack.robot, TickContext(stack.dt, pairs))
    return rows is not None and bool(np.min(rows[0] @ q_dot - rows[1]) < 1e-7)


@pytest.mark.parametrize("top", ["pose", "posture"])
@pytest.mark.parametrize("regime", list(REGIMES))
def test_collision_damper(stack_yaml, top, regime):
    """The damper's rows n^T J_o q' >= -ξ (L - L_s)/(L_i - L_s): on the first
    level (with the pose task: its closed form checked against them; with a
    posture task: in its QP) and on the second (rows [Z; C Z] of the null-space
    problem); pairs approaching fast enough that they bind on many ticks."""
    a, b = twins(stack_yaml(DAMPED.format(top=top, xi=0.02)))
    rng = np.random.default_rng([len(top), len(regime)])
    diffs, binds = Diffs(), 0
    for _ in range(80):
        case = random_case(rng, a, outside=-0.1, target_step=0.1)
        pairs = pairs_at(a, case.q, rng.uniform(*REGIMES[regime], 3), rng)
        ca, cb = tick_both(a, b, case, pairs, cold=True)
        assert ca.ok == cb.ok and ca.beta == cb.beta and ca.warnings == cb.warnings
        if ca.ok:
            diffs.add(a, ca, cb)
            binds += _damper_binds(a, case, pairs, ca.q_dot)
    diffs.check()
    if regime == "beta 1":   # every pair beyond L_i = 0.3: no rows
        assert binds == 0
    else:
        assert binds > 5, binds


def test_collision_damper_from_points(stack_yaml):
    """Closest pairs computed natively from obstacle points feed the damper too
    (the same command, or the same NoSolutionFound)."""
    a, b = twins(stack_yaml(DAMPED.format(top="pose", xi=0.05)))
    rng = np.random.default_rng(7)
    nat = b._native

    def outcome(f, *args, **kw):
        nat.reset()
        try:
            return f(*args, **kw)
        except NoSolutionFound as exc:
            return str(exc)

    solved = 0
    for _ in range(40):
        case = random_case(rng, a, outside=-0.1, n_points=20, spread=0.2)
        pairs = pairs_for(a, case, max_distance=0.5)
        b.pose.set_target(case.target, case.velocity)
        x_pairs = outcome(b.solve, case.q, pairs)
        x_pts = outcome(nat.solve_points, case.q, case.points, max_distance=0.5)
        assert type(x_pairs) is type(x_pts)
        if isinstance(x_pts, str):
            assert x_pts.split(" after")[0] == x_pairs.split(" after")[0]
        else:
            solved += 1
            assert np.max(np.abs(x_pts - x_pairs)) < 1e-9
    assert solved > 20


def test_the_position_margins_band_native_equal_to_python(root):
    """tasks/carry.yaml's 0.02 rad margin: joints in the band between the URDF
    range and the shrunk one (and beyond the URDF range), native equal to Python."""
    from wbc.limits import JointPositionLimit

    a, b = twins(root / "tasks" / "carry.yaml")
    pos = next(lim for lim in a.limits if type(lim) is JointPositionLimit)
    assert pos.margin == pytest.approx(0.02)
    rng = np.random.default_rng(7)
    d = Diffs()
    lo, hi = pos.q_min_hard, pos.q_max_hard
    for _ in range(40):
        case = random_case(rng, a)
        k = rng.choice(a.robot.nv, 3, replace=False)
        case.q[k[0]] = lo[k[0]] + rng.uniform(0.0, 0.02)       # in the band
        case.q[k[1]] = hi[k[1]] - rng.uniform(0.0, 0.02)
        case.q[k[2]] = hi[k[2]] + rng.uniform(0.0, 0.01)       # beyond the URDF range
        for s in (a, b):
            _acc(s).reset()
        ca, cb = tick_both(a, b, case, [], cold=True)
        assert ca.ok and cb.ok
        d.add(a, ca, cb)
        assert ca.q_dot[k[0]] >= -1e-12 and ca.q_dot[k[1]] <= 1e-12     # never outwards
    d.check()


def _tick_against_plain(a, b, plain, case, pairs, d: Diffs) -> bool:
    """One cold tick of the Python twin ``a`` and the native ``b`` (their
    difference added to ``d``, both solved, no NaN) and of ``plain``, the same
    stack without the lower box: whether the lower box changed the command."""
    ca, cb = tick_both(a, b, case, pairs, cold=True)
    plain.pose.set_target(case.target, case.velocity)
    plain.solver.reset()
    cp = plain.step(case.q, pairs)
    assert ca.ok and cb.ok and np.isfinite(cb.q_dot).all()
    d.add(a, ca, cb)
    return bool(np.max(np.abs(ca.q_dot - cp.q_dot)) > 1e-6)


def test_the_position_reserve_native_equal_to_python(root):
    """A reserve of the range for the first level (``joint_position.reserve``):
    joints inside the reserve's band, in the margin's and beyond the range,
    with obstacles near (the repulsion below the pose task) and without, native
    equal to Python; the levels below never take a joint further into the band
    than the first level does."""
    from wbc.limits import JointPositionLimit

    a, b = twins(root / "tasks" / "carry.yaml")
    plain, _ = twins(root / "tasks" / "carry.yaml")     # (Python, no reserve: what it changes)
    for s in (a, b, plain):     # (without the acceleration limit, which would bind first)
        s.limits.remove(_acc(s))
        pos = next(lim for lim in s.limits if type(lim) is JointPositionLimit)
        assert pos.reserve == pytest.approx(0.15)            # tasks/carry.yaml's
        if s is plain:
            s.limits[s.limits.index(pos)] = JointPositionLimit(s.robot, pos.margin, 0.0)
        s.use_engine(s.engine)
    assert b.engine == "native" and a.engine == "python"
    pos = next(lim for lim in a.limits if type(lim) is JointPositionLimit)
    rng = np.random.default_rng(11)
    d = Diffs()
    lo, hi = pos.q_min, pos.q_max
    changed = 0
    for i in range(60):
        case = random_case(rng, a)
        k = rng.choice(a.robot.nv, 3, replace=False)
        case.q[k[0]] = lo[k[0]] + rng.uniform(0.0, 0.15)       # in the reserve's band
        case.q[k[1]] = hi[k[1]] - rng.uniform(0.0, 0.15)
        case.q[k[2]] = hi[k[2]] + rng.uniform(0.0, 0.03)       # in the margin or beyond
        regime = REGIMES["beta 0"] if i % 2 else REGIMES["beta between"]
        pairs = pairs_at(a, case.q, rng.uniform(*regime, 2), rng) if i % 3 else []
        changed += _tick_against_plain(a, b, plain, case, pairs, d)
    d.check()
    assert changed >= 3, changed     # the reserve binds on some of these ticks (3 of 60)


def test_a_python_limits_lower_box_is_called_back_in_the_native_tick(root):
    """A user's limit with a ``box_lower`` of its own (here a subclass of the
    position limit, so not its compiled twin) runs through the native callback,
    lower box included: native equal to Python, and different from the same
    stack without the lower box where it binds."""
    from wbc.limits import JointPositionLimit

    class Mine(JointPositionLimit):
        name = "mine"

    a, b = twins(root / "tasks" / "carry.yaml")
    plain, _ = twins(root / "tasks" / "carry.yaml")
    for s in (a, b, plain):
        s.limits.remove(_acc(s))
        pos = next(lim for lim in s.limits if type(lim) is JointPositionLimit)
        s.limits[s.limits.index(pos)] = Mine(s.robot, pos.margin, 0.0 if s is plain else 0.15)
        s.use_engine(s.engine)
    assert b.engine == "native" and "limit 'mine'" in b._native.callbacks
    lim = next(x for x in a.limits if type(x) is Mine)
    rng = np.random.default_rng(11)
    d, changed = Diffs(), 0
    for i in range(60):
        case = random_case(rng, a)
        k = rng.choice(a.robot.nv, 2, replace=False)
        case.q[k[0]] = lim.q_min[k[0]] + rng.uniform(0.0, 0.15)
        case.q[k[1]] = lim.q_max[k[1]] - rng.uniform(0.0, 0.15)
        pairs = pairs_at(a, case.q, rng.uniform(0.02, 0.09, 2), rng) if i % 3 else []
        changed += _tick_against_plain(a, b, plain, case, pairs, d)
    d.check()
    assert changed >= 4, changed
