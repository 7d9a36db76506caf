"""Every library task type natively (its C++ twin, ``src/tasks.hpp``) and any
other task through the callback (its own ``compute_rows`` called from the
native tick): native equal to Python on seeded random states, limits active
and inactive, at β 0, between and 1 where a repulsion is present; the same
warnings, ``ok`` and ``NoSolutionFound``; never a NaN command.

Both engines start every tick cold (as in test_avoid_equivalence).  A tick
where no QP ran (closed forms, unconstrained optima) is equal to ``TOL``.  A
tick where proxsuite ran (a limit binds) is equal to its tolerance only: on
these near-singular random states proxsuite's answer moves by up to ~5e-5
under rounding alone (the Python engine against itself with its null-space
bases rotated: 22 % of the ticks of the masked pose case beyond 1e-9, up to
4.7e-5), so those ticks are held to ``QP_TOL``.  A tick where proxsuite gave
up on a level in one engine only is not compared (at most 10 %), nor one where
the reference's proxsuite gave up on a level the native engine solved exactly
(its exact levels: ``EXACT_QP_MIN_VARS``; with the others at most half the ticks).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from wbc.config.task import TaskConfig
from wbc.errors import NoSolutionFound
from wbc.limits import JointPositionLimit, JointVelocityLimit
from wbc.native.testing import pairs_at, pairs_for, random_case
from wbc.robot import load_robot
from wbc.stack import Stack, load_stack
from wbc.tasks import (
    ComTask,
    DampingTask,
    OrientationTask,
    PoseTask,
    PositionTask,
    PostureTask,
    RelativePoseTask,
    RepulsionTask,
    Task,
)
from wbc.tasks.registry import register_task

TOL = 1e-9
QP_TOL = 1e-4
REGIMES = {"beta 0": (0.02, 0.09), "beta between": (0.12, 0.45), "beta 1": (0.52, 0.8)}


# ---------------------------------------------------------------- helpers
def _pair(build, robot_file, limits: bool, engine_pair=("python", "native")):
    """The same stack twice (``build(robot) -> (levels, extra limits)``), one per engine."""
    out = []
    for eng in engine_pair:
        robot = load_robot(robot_file)
        levels, extra = build(robot)
        lims = ([JointPositionLimit(robot), JointVelocityLimit(robot)] if limits else []) + extra
        out.append(Stack(robot, levels, lims, engine=eng))
    a, b = out
    assert a.engine == "python" and b.engine == "native"
    a.solver.diagnostics = True
    return a, b


def _compare(a, b, ticks, limits: bool) -> float:
    """Run ``ticks`` (q, pairs, targets(stack)) on both, cold; the largest
    difference; asserts the rules of the module docstring."""
    diffs = []
    odd = exact = 0
    for q, pairs, targets in ticks:
        for s in (a, b):
            targets(s)
        a.solver.reset()
        b._native.reset()
        exact0 = b._native._eng.exact_solves
        ca, cb = a.step(q, pairs), b.step(q, pairs)
        assert ca.ok == cb.ok, (ca.message, cb.message)
        assert ca.warnings == cb.warnings and ca.beta == cb.beta
        assert np.all(np.isfinite(cb.q_dot)) and cb.engine == "native"
        d = float(np.max(np.abs(ca.q_dot - cb.q_dot)))
        if b._native._eng.exact_solves > exact0 and a.solver.info.skipped and \
                not b._native.skipped:
            # proxsuite gave up where the native engine solved the level exactly
            # (its exact levels, the first one included: a different answer by design)
            exact += 1
            continue
        if [k for k, _ in a.solver.info.skipped] != [k for k, _ in b._native.skipped]:
            # proxsuite gave up on a level in one engine only (max_iter, infeasible
            # by its tolerance): the two commands solve different problems
            odd += 1
            continue
        qp = any(i > 0 for i in a.solver.info.iterations) or a.solver.backend.last_iterations > 0
        assert d < (QP_TOL if qp else TOL), (d, qp)
        if not limits:
            assert d < TOL, d
        diffs.append(d)
    assert odd <= 0.1 * len(ticks), odd
    assert exact + odd <= 0.5 * len(ticks), (exact, odd)
    return max(diffs)


def _targets(rng, kinds):
    """A function setting random targets on a stack's tasks, by name."""
    vals = {}
    for name, kind in kinds.items():
        if kind == "p3":
            vals[name] = (rng.normal(0.0, 0.3, 3) + [0.6, -0.3, 0.3], rng.normal(0, 0.1, 3))
        elif kind == "rot":
            vals[name] = (pin.exp3(rng.normal(0.0, 1.0, 3)), rng.normal(0, 0.2, 3))
        elif kind == "se3":
            vals[name] = (pin.SE3(pin.exp3(rng.normal(0.0, 1.0, 3)),
                                  rng.normal(0.0, 0.3, 3) + [0.6, -0.3, 0.3]),
                          rng.normal(0, 0.1, 6))
        elif kind == "com":
            vals[name] = (rng.normal(0.0, 0.05, 3) + [0.05, 0.0, 0.9], None)

    def apply(s):
        for name, (x, v) in vals.items():
            t = s.task(name)
            if v is None:
                t.set_target(x)
            else:
                t.set_target(x, v)
    return apply


BAXTER = "robots/baxter.yaml"
ARM = ["right_s0", "right_s1", "right_e0", "right_e1", "right_w0", "right_w1", "right_w2"]

#: name -> (levels builder, targets kind per task name)
CASES = {
    "position world": (lambda r: [[PositionTask(r, name="p")], [PostureTask(r, ARM)]],
                       {"p": "p3"}),
    "position local point mask": (lambda r: [[PositionTask(
        r, point=[0.02, -0.01, 0.08], axes="local", mask=[True, False, True],
        axis_weights=[2.0, 1.0, 0.5], name="p", max_error=0.05)], [PostureTask(r, ARM)]],
        {"p": "p3"}),
    "orientation local": (lambda r: [[OrientationTask(r, name="o", gain=[3, 4, 5])],
                                     [PostureTask(r, ARM)]], {"o": "rot"}),
    "orientation world mask": (lambda r: [[OrientationTask(
        r, axes="world", mask=[True, True, False], name="o")], [DampingTask(r)]],
        {"o": "rot"}),
    "pose world": (lambda r: [[PoseTask(r, axes="world", name="x")], [PostureTask(r, ARM)]],
                   {"x": "se3"}),
    "pose local mask weights": (lambda r: [[PoseTask(
        r, mask=[True, True, False, True, True, True], axis_weights=[1, 2, 1, 0.5, 0.5, 3],
        name="x")], [PostureTask(r, ARM)]], {"x": "se3"}),
    "pose world mask": (lambda r: [[PoseTask(
        r, axes="world", mask=[True, True, True, False, False, True], name="x")],
        [PostureTask(r, ARM)]], {"x": "se3"}),
    "com and damping": (lambda r: [[ComTask(r, mask=[True, True, False], name="c")],
                                   [PostureTask(r, ARM), (DampingTask(r), 0.1)]],
                        {"c": "com"}),
    "one weighted level": (lambda r: [[(PositionTask(r, name="p"), 3.0),
                                       (OrientationTask(r, name="o"), 0.5),
                                       (DampingTask(r, ARM[:3]), 0.01)]],
                           {"p": "p3", "o": "rot"}),
}


@pytest.mark.parametrize("limits", [False, True], ids=["no limits", "limits"])
@pytest.mark.parametrize("case", list(CASES))
def test_library_twins_equal_python(root, case, limits):
    build, kinds = CASES[case]
    a, b = _pair(lambda r: (build(r), []), root / BAXTER, limits)
    assert b._native.callbacks == []
    rng = np.random.default_rng([len(case), limits])
    ticks = []
    for _ in range(40):
        q = a.robot.random_configuration(rng, 1.02 if limits else 0.9)
        ticks.append((q, [], _targets(rng, kinds)))
    _compare(a, b, ticks, limits)


def test_first_tick_targets_are_the_current_ones(root):
    """No target given: the first tick holds the frame (and the CoM) where it
    is, on both engines, and writes it to the Python object."""
    def build(r):
        return ([[PositionTask(r, name="p"), OrientationTask(r, name="o"),
                  RelativePoseTask(r, r.config.ee_frame, "right_upper_elbow", name="rel")],
                 [ComTask(r, name="c")]], [])

    a, b = _pair(build, root / BAXTER, False)
    q = a.robot.random_configuration(np.random.default_rng(3))
    ca, cb = a.step(q), b.step(q)
    for n in ("p", "o", "c"):
        np.testing.assert_allclose(b.task(n).target, a.task(n).target, atol=1e-12)
    np.testing.assert_allclose(b.task("rel").target.homogeneous,
                               a.task("rel").target.homogeneous, atol=1e-12)
    assert np.max(np.abs(ca.q_dot - cb.q_dot)) < TOL and np.max(np.abs(cb.q_dot)) < 1e-6


def test_set_mask_at_run_time(root):
    """``Masked.set_mask`` between ticks: both engines drop the row from the next
    tick on (issue 20: relax an EE direction at run time), as a task built with
    that mask does; restored, the first command again."""
    mask = [True, True, False, True, True, True]
    a, b = _pair(lambda r: ([[PoseTask(r, axes="world", name="x")], [PostureTask(r, ARM)]], []),
                 root / BAXTER, True)
    ref, _ = _pair(lambda r: ([[PoseTask(r, axes="world", mask=mask, name="x")],
                               [PostureTask(r, ARM)]], []), root / BAXTER, True)
    rng = np.random.default_rng(20)
    q = a.robot.random_configuration(rng, 0.8)
    a.robot.update(q)
    T = pin.SE3(a.robot.ee_pose())
    T.translation = T.translation + [0.0, 0.0, 0.05]
    ref.task("x").set_target(T)
    masked = ref.step(q).q_dot
    out = []
    for m in (None, mask, None):
        for s in (a, b):
            s.task("x").set_target(T)
            s.task("x").set_mask(m)
        ca, cb = a.step(q), b.step(q)
        assert np.max(np.abs(ca.q_dot - cb.q_dot)) < TOL
        out.append(cb.q_dot)
    np.testing.assert_allclose(out[1], masked, atol=TOL)
    np.testing.assert_allclose(out[0], out[2], atol=TOL)
    assert np.max(np.abs(out[0] - out[1])) > 1e-3
    assert b.task("x").rows.tolist() == list(range(6)) if b.task("x").rows is not None else True


def test_relative_pose_on_both_arms_at_every_beta(root):
    """tasks/both_arms.yaml: the self-collision task, the relative pose, the
    pose, the repulsion, the posture and the damping natively; β 0, between
    and 1, the limits active and inactive."""
    path = root / "tasks" / "both_arms.yaml"
    a, b = load_stack(path), load_stack(path)
    a.use_engine("python")
    a.solver.diagnostics = True
    assert b.engine == "native" and b._native.callbacks == []
    rng = np.random.default_rng(15)
    for regime, (lo, hi) in REGIMES.items():
        ticks = []
        for k in range(20):
            q = a.robot.random_configuration(rng, 1.0 if k % 2 else 0.8)
            pairs = pairs_at(a, q, sorted(rng.uniform(lo, hi, 2)), rng)
            T = pin.SE3(pin.exp3(rng.normal(0, 0.5, 3)), rng.normal(0, 0.2, 3) + [0.7, 0, 0.3])
            ticks.append((q, pairs, lambda s, T=T: s.task("box").set_target(T)))
        _compare(a, b, ticks, True)
        if regime == "beta between":
            assert 0.0 < b.last_beta < 1.0


# ------------------------------------------------------------- callbacks
class HeightConfig(TaskConfig):
    type: str = "test_height"


@register_task("test_height", config=HeightConfig)
class HeightTask(Task):
    """A user's task, defined here: a frame's height to ``z`` (m), its row
    weighted, its speed scaled by β and reading the context (dt, q_ref)."""

    def __init__(self, robot, frame: str, z: float = 0.4, name: str = "height") -> None:
        self.name = name
        self.frame_id = robot.frame_id(frame)
        self.z = z
        self.row_weight = np.array([3.0])
        self.seen: list[tuple] = []

    def compute_error(self, robot, ctx):
        return np.array([self.z - robot.data.oMf[self.frame_id].translation[2]])

    def compute_jacobian(self, robot, ctx):
        J = pin.getFrameJacobian(robot.model, robot.data, self.frame_id,
                                 pin.LOCAL_WORLD_ALIGNED)
        return J[2:3].copy()

    def compute_rows(self, robot, ctx=None):
        self.seen.append((ctx.dt, ctx.beta, None if ctx.q_ref is None else ctx.q_ref.copy(),
                          len(ctx.pairs)))
        return self.compute_jacobian(robot, ctx), (0.5 + ctx.beta) * 4.0 * \
            self.compute_error(robot, ctx)


class NullDirection(Task):
    """Unregistered: asks a speed along the first direction the levels above
    leave free (reads ``ctx.higher_null_space()``); constant Gram when none."""

    needs_higher = True

    def __init__(self, nv: int, name: str = "null") -> None:
        self.name = name
        self.nv = nv

    def compute_error(self, robot, ctx):
        return np.array([0.2])

    def compute_jacobian(self, robot, ctx):
        if ctx.higher_jacobian is None:
            return np.eye(self.nv)[:1]
        return ctx.higher_null_space()[:, :1].T.copy()


class Selected(DampingTask):
    """An unregistered subclass of a library task: the callback, with its gram."""


def _user_stack(r):
    return [[PoseTask(r, name="pose")],
            [(RepulsionTask(r, name="repulsion"), "1 - beta"), (PostureTask(r), "beta"),
             HeightTask(r, "right_upper_elbow"), NullDirection(r.nv)],
            [(Selected(r, ARM[3:], name="sel"), 0.5)]]


@pytest.mark.parametrize("limits", [False, True], ids=["no limits", "limits"])
def test_user_tasks_run_through_the_callback_at_every_beta(root, limits):
    """Tasks defined in this file inside the native tick: a registered plugin
    type, one that reads the null space of the levels above, an unregistered
    subclass with a Gram matrix; the rest native.  Native equals Python at β
    0, between and 1, and the callback sees the tick's dt, β, q_ref and pairs."""
    a, b = _pair(lambda r: (_user_stack(r), []), root / BAXTER, limits)
    assert b._native.callbacks == ["task 'height'", "task 'null'", "task 'sel'"]
    rng = np.random.default_rng([7, limits])
    for lo, hi in REGIMES.values():
        ticks = []
        for _ in range(15):
            case = random_case(rng, a, outside=0.01 if limits else -0.05)
            pairs = pairs_at(a, case.q, sorted(rng.uniform(lo, hi, 2)), rng)
            ticks.append((case.q, pairs, lambda s, c=case: s.pose.set_target(c.target,
                                                                             c.velocity)))
        _compare(a, b, ticks, limits)
    ha, hb = a.task("height").seen, b.task("height").seen
    assert len(ha) == len(hb) > 0
    for (dta, ba, qa, na), (dtb, bb, qb, nb) in zip(ha, hb, strict=True):
        assert dta == dtb and ba == bb and na == nb and qa is None and qb is None
    q = a.robot.random_configuration(rng)
    q_ref = q + 0.01
    ca, cb = a.step(q, (), q_ref), b.step(q, (), q_ref)
    np.testing.assert_array_equal(hb[-1][2], q_ref)
    assert np.max(np.abs(ca.q_dot - cb.q_dot)) < (QP_TOL if limits else TOL)


def test_self_collision_twin_with_pairs_active(root):
    """The self-collision twin where its link pairs are nearer than L_max (and
    one nearer than L_min): rows and command equal to Python, no limits."""
    from wbc.tasks import SelfCollisionTask

    groups = [["left_lower_forearm", "left_wrist", "left_gripper_base_link"],
              ["right_lower_forearm", "right_wrist", "right_gripper_base_link"]]

    def build(r):
        return [[SelfCollisionTask(r, groups=groups, L_min=0.05, L_max=0.4, name="apart")],
                [DampingTask(r)]], []

    a, b = _pair(build, root / "robots" / "baxter_both_arms.yaml", False)
    assert b._native.callbacks == []
    rng = np.random.default_rng(44)
    seen = 0
    near = 0
    for _ in range(400):
        q = a.robot.random_configuration(rng)
        a.robot.update(q)
        L = a.task("apart").distances(a.robot)
        if min(L.values()) >= 0.4:
            continue
        seen += 1
        near += min(L.values()) < 0.05
        qa, qb = a.solve(q), b.solve(q)
        assert np.max(np.abs(qa - qb)) < TOL
        if seen >= 25:
            break
    assert seen >= 10 and near >= 1, (seen, near)


def test_a_python_blend_runs_native(root):
    """β from a self-collision task (the callback's blend): the stack stays
    native, β and the command are Python's."""
    text = (root / "tasks" / "both_arms.yaml").read_text().replace(
        "blend:\n  tasks: [repulsion]", "blend:\n  tasks: [arms_apart]")
    path = root / "tasks" / "_test_blend_both_arms.yaml"
    try:
        path.write_text(text)
        a, b = load_stack(path), load_stack(path)
    finally:
        path.unlink()
    a.use_engine("python")
    assert b.engine == "native"
    rng = np.random.default_rng(29)
    betas = []
    for _ in range(30):
        q = a.robot.random_configuration(rng)
        ca, cb = a.step(q), b.step(q)
        assert ca.beta == cb.beta and ca.ok == cb.ok and ca.warnings == cb.warnings
        assert np.max(np.abs(ca.q_dot - cb.q_dot)) < QP_TOL
        betas.append(cb.beta)
    assert min(betas) < 1.0


def test_callback_errors_and_nan_rows_are_the_python_engines(root):
    """A callback that raises: the same exception from both engines; rows with
    a NaN: both refuse the tick alike (no NaN command)."""
    class Broken(Task):
        name = "broken"
        nan = False

        def compute_error(self, robot, ctx):
            if not self.nan:
                raise RuntimeError("the user's task failed")
            return np.array([np.nan])

        def compute_jacobian(self, robot, ctx):
            return np.ones((1, robot.nv))

    res = []
    for eng in ("python", "native"):
        r = load_robot(root / BAXTER)
        t = Broken()
        s = Stack(r, [[PoseTask(r)], [t]], [JointVelocityLimit(r)], engine=eng)
        q = r.random_configuration(np.random.default_rng(1))
        with pytest.raises(RuntimeError, match="the user's task failed"):
            s.solve(q)
        t.nan = True
        try:
            s.solve(q)
            res.append("solved")
        except (NoSolutionFound, ValueError) as exc:
            res.append(type(exc).__name__)
        cmd = s.step(q)
        assert np.all(np.isfinite(cmd.q_dot))
        res.append(cmd.ok)
    assert res[:2] == res[2:]


def test_solve_points_hands_the_callback_closest_pairs(root):
    """``solve_points`` (pairs computed in C++): the callback's context holds
    them as ClosestPair objects, the command equals the Python one with the
    same pairs."""
    a, b = _pair(lambda r: (_user_stack(r), []), root / BAXTER, False)
    rng = np.random.default_rng(31)
    case = random_case(rng, a, outside=-0.05, n_points=4, spread=0.15)
    for s in (a, b):
        s.pose.set_target(case.target, case.velocity)
    pairs = pairs_for(a, case, max_distance=0.5)
    qa = a.solve(case.q, pairs)
    qb = b._native.solve_points(case.q, case.points, max_distance=0.5)
    assert np.max(np.abs(qa - qb)) < TOL
    assert b.task("height").seen[-1][3] == len(pairs) > 0


# ---------------------------------------------------------- floating base
def test_humanoid_floating_base_native(root):
    """tasks/humanoid.yaml (Talos: a free-flyer, nq 39, nv 38): the feet, the
    CoM, the hand's position and the posture natively, equal to Python; the
    joint position limit on the 1-DOF joints only; a posture on the floating
    base too (pin.difference / dDifference)."""
    path = root / "tasks" / "humanoid.yaml"
    for limits in (False, True):
        a, b = load_stack(path), load_stack(path)
        a.use_engine("python")
        a.solver.diagnostics = True
        if not limits:
            a.limits.clear()
            b.limits.clear()
        assert b.engine == "native" and b._native.callbacks == [] and b.robot.nq == 39
        # proxsuite on every level, as the reference (the exact levels a whole body
        # gets by default are held to a tight reference in test_exact_qp)
        b._native._eng.set_exact_qp(0)
        rng = np.random.default_rng([39, limits])
        ticks = [(a.robot.random_configuration(rng, 1.05 if limits else 0.9), [],
                  _targets(rng, {"hand": "p3"})) for _ in range(30)]
        _compare(a, b, ticks, limits)
    # the base in a posture task: the non-1-DOF path
    def build(r):
        return [[PostureTask(r, [r.floating_joint, "arm_right_1_joint"], gain=2.0)],
                [DampingTask(r)]], []

    a, b = _pair(build, root / "robots" / "talos.yaml", True)
    rng = np.random.default_rng(40)
    ticks = [(a.robot.random_configuration(rng), [], lambda s: None) for _ in range(20)]
    _compare(a, b, ticks, True)


def test_humanoid_rollout_integrates_on_the_manifold(root):
    """Native ticks one by one on the free-flyer, the configuration integrated
    with RobotModel.integrate, equal the Python engine's trajectory."""
    path = root / "tasks" / "humanoid.yaml"
    a, b = load_stack(path), load_stack(path)
    a.use_engine("python")
    b._native._eng.set_exact_qp(0)   # (proxsuite as the reference: see above)
    qa = qb = a.robot.neutral()
    for k in range(40):
        for s in (a, b):
            s.task("hand").set_target([0.3, -0.3, 0.9 + 0.002 * k])
        ca, cb = a.step(qa), b.step(qb)
        assert ca.ok and cb.ok
        qa, qb = ca.q_target, cb.q_target
        assert np.max(np.abs(qa - qb)) < 1e-8
    assert np.linalg.norm(qb[3:7]) == pytest.approx(1.0, abs=1e-12)   # a unit quaternion


def test_humanoid_no_solution_found_same(root, tmp_path):
    """proxsuite out of iterations on the whole body's first level (the feet's
    closed form outside the limits): both engines raise the same
    NoSolutionFound from ``solve`` and hold the same position from ``step``
    (the native engine with its exact levels off); with them on (the default)
    the native engine solves that level exactly: no NoSolutionFound from it."""
    text = (root / "tasks" / "humanoid.yaml").read_text().replace(
        "../robots/talos.yaml", str(root / "robots" / "talos.yaml"))
    path = tmp_path / "starved.yaml"
    path.write_text(text + "solver:\n  settings: {max_iter: 1}\n")
    a, b, c = load_stack(path), load_stack(path), load_stack(path)
    a.use_engine("python")
    b._native._eng.set_exact_qp(0)   # (the native engine's exact levels solve these: c)
    rng = np.random.default_rng(77)
    failed = 0
    for _ in range(25):
        q = a.robot.random_configuration(rng, 1.05)
        errs = []
        for s in (a, b):
            s.solver.reset() if s is a else s._native.reset()
            try:
                s.solve(q)
                errs.append(None)
            except NoSolutionFound as exc:
                errs.append((exc.level, exc.status, str(exc).split(" (")[0]))
        assert errs[0] == errs[1], errs
        failed += errs[0] is not None
        a.solver.reset()
        b._native.reset()
        ca, cb = a.step(q), b.step(q)
        assert ca.ok == cb.ok and np.all(np.isfinite(cb.q_dot))
        if not ca.ok:
            assert not np.any(cb.q_dot) and np.array_equal(cb.q_target, ca.q_target)
        # the exact levels (the default): the first level's QP needs no iterations
        c._native.reset()
        try:
            c.solve(q)
        except NoSolutionFound as exc:
            assert exc.level != 0, str(exc)
    assert failed > 5
