"""Near-singular levels are damped (issue 16, "Controller faults"): the
singularity-robust damped least squares of wbc.qp.hierarchy ("Near-singular
directions"), against its closed form ``V diag(σ/(σ² + λ²)) U^T b`` with
``λ² = λ_max² (1 - (σ/σ_0)²)``; far from singular, exactly the undamped (A28)."""

from __future__ import annotations

import numpy as np
import pytest

from wbc.qp import Constraints, HierarchicalSolver, Level, paper_closed_form
from wbc.qp.hierarchy import DAMPING_MAX, DAMPING_THRESHOLD, null_space

FREE = Constraints(np.full(7, -1e6), np.full(7, 1e6))
S0, LMAX = DAMPING_THRESHOLD, DAMPING_MAX


def dls(M: np.ndarray, b: np.ndarray, s0: float = S0, lmax: float = LMAX,
        eps: float = 1e-10) -> np.ndarray:
    """The closed form: V diag(σ/(σ² + λ² + ε)) U^T b, λ² only below σ_0 (ε the
    solver's regularisation, 1e-10: its bias ε/σ² is 1e-5 at σ = 0.003)."""
    U, s, Vt = np.linalg.svd(M, full_matrices=False)
    lam2 = np.where(s < s0, lmax**2 * (1 - (s / s0) ** 2), 0.0)
    return Vt.T @ ((U.T @ b) * s / (s * s + lam2 + eps))


def _two_levels(rng, sigma: float):
    """A 6 x 7 EE-like top level and a scalar second-level row whose projection
    on the top level's 1-D null space has norm ``sigma``."""
    Je, xe = rng.normal(size=(6, 7)), rng.normal(size=6)
    n = null_space(Je)[:, 0]
    r = rng.normal(size=7)
    r -= (r @ n) * n                      # the row's part outside the null space...
    Jo = (r + sigma * n)[None]            # ...plus sigma along it: |Jo N| = sigma
    xo = np.array([0.2])
    return Je, xe, Jo, xo, n


@pytest.mark.parametrize("sigma", [0.005, -0.005, 1e-4, 0.015])
def test_a_near_singular_row_gets_the_damped_least_squares(sigma):
    """The issue's case: |J_o N| = 0.005 passes the rank test; the level's answer
    is the closed-form damped least squares, not b/σ, and bounded by
    |b|/σ_0 (it was 0.2/0.005 = 40 rad/s along N)."""
    rng = np.random.default_rng(3)
    Je, xe, Jo, xo, n = _two_levels(rng, sigma)
    x = HierarchicalSolver(7).solve([Level(Je, xe, 1.0), Level(Jo, xo, 1.0)], FREE)
    x1 = np.linalg.pinv(Je) @ xe
    z_ref = dls((Jo @ n)[:, None], xo - Jo @ x1)
    np.testing.assert_allclose(x, x1 + n * z_ref[0], atol=1e-8)
    np.testing.assert_allclose(Je @ x, xe, atol=1e-8)           # the top level untouched
    assert abs(n @ x) <= np.abs(xo - Jo @ x1)[0] / S0 + 1e-9


def test_the_damped_answer_turns_smoothly_through_the_singularity():
    """As σ = J_o N passes through 0 the command moves continuously (it jumped
    from +b/σ to -b/σ: the ±(0.67, 0, -1.5, 0, 1.34, 0, -0.49) rad/s flips)."""
    rng = np.random.default_rng(5)
    xs = []
    for sigma in np.linspace(-0.01, 0.01, 41):
        Je, xe, Jo, xo, n = _two_levels(np.random.default_rng(5), sigma)
        xs.append(HierarchicalSolver(7).solve([Level(Je, xe, 1.0), Level(Jo, xo, 1.0)], FREE))
    steps = np.abs(np.diff(np.array(xs), axis=0)).max()
    assert steps < 0.2            # 41 samples over 2 cm/rad; undamped: 80 rad/s at 0
    off = HierarchicalSolver(7, damping_threshold=0.0)
    Je, xe, Jo, xo, n = _two_levels(rng, 0.0005)
    assert np.abs(off.solve([Level(Je, xe, 1.0), Level(Jo, xo, 1.0)], FREE)).max() > 50


@pytest.mark.parametrize("sigma", [0.05, 0.5])
def test_far_from_singular_the_level_is_exactly_undamped(sigma):
    """σ >= σ_0: the same answer as with the damping off, and (A28)."""
    rng = np.random.default_rng(4)
    Je, xe, Jo, xo, _ = _two_levels(rng, sigma)
    lv = [Level(Je, xe, 1.0), Level(Jo, xo, 1.0)]
    on = HierarchicalSolver(7).solve(lv, FREE)
    off = HierarchicalSolver(7, damping_threshold=0.0).solve(lv, FREE)
    np.testing.assert_array_equal(on, off)
    np.testing.assert_allclose(on, paper_closed_form(Je, xe, Jo, xo, None, None, 0.0),
                               atol=1e-8)


@pytest.mark.parametrize("general", [False, True])
def test_a_near_singular_first_level_is_damped_in_its_near_singular_direction_only(general):
    """A 6 x 7 top level with one singular value 0.004 (an elbow straight): that
    direction gets the damped gain, the five others stay exact.  Both paths of
    the first level: the SVD closed form (scalar weight) and the QP's Hessian
    (per-row weights of 1: the general path)."""
    rng = np.random.default_rng(7)
    U, _ = np.linalg.qr(rng.normal(size=(6, 6)))
    V, _ = np.linalg.qr(rng.normal(size=(7, 7)))
    s = np.array([1.2, 0.9, 0.6, 0.4, 0.2, 0.004])
    J = U @ np.diag(s) @ V[:, :6].T
    b = rng.normal(size=6)
    w = np.ones(6) if general else 1.0
    x = HierarchicalSolver(7).solve([Level(J, b, w), Level(np.eye(7)[:1], np.zeros(1), 1.0)],
                                    FREE)
    np.testing.assert_allclose(x - V[:, 6] * (V[:, 6] @ x), dls(J, b), atol=1e-8)
    # exact in the five well-conditioned directions
    np.testing.assert_allclose((U.T @ (J @ x))[:5], (U.T @ b)[:5], atol=1e-8)


def test_a_multi_dimensional_lower_level_is_damped_in_its_projected_rows():
    """A 3-D top task leaves 4 directions; a 3-row level below with one
    projected singular value 0.003 gets the damped least squares there (the
    backend's path: a level of more than one free direction)."""
    rng = np.random.default_rng(9)
    Je, xe = rng.normal(size=(3, 7)), rng.normal(size=3)
    Z = null_space(Je)
    Uo, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    Vo, _ = np.linalg.qr(rng.normal(size=(4, 4)))
    M = Uo @ np.diag([0.8, 0.3, 0.003]) @ Vo[:, :3].T          # = J_o Z, 3 x 4
    Jo = M @ Z.T + rng.normal(size=(3, 3)) @ Je           # (Je's rows: outside Z)
    xo = rng.normal(size=3)
    x = HierarchicalSolver(7).solve([Level(Je, xe, 1.0), Level(Jo, xo, 1.0)], FREE)
    x1 = np.linalg.pinv(Je) @ xe
    np.testing.assert_allclose(x, x1 + Z @ dls(Jo @ Z, xo - Jo @ x1), atol=1e-7)


def test_the_settings_are_checked_and_zero_turns_the_damping_off():
    with pytest.raises(ValueError, match="damping_threshold"):
        HierarchicalSolver(7, damping_threshold=float("nan"))
    with pytest.raises(ValueError, match="damping_max"):
        HierarchicalSolver(7, damping_max=-1.0)
    rng = np.random.default_rng(3)
    Je, xe, Jo, xo, n = _two_levels(rng, 0.005)
    x = HierarchicalSolver(7, damping_max=0.0).solve([Level(Je, xe, 1.0), Level(Jo, xo, 1.0)],
                                                     FREE)
    x1 = np.linalg.pinv(Je) @ xe
    # b/σ, to ε/σ² = 4e-6
    np.testing.assert_allclose(n @ x, ((xo - Jo @ x1) / (Jo @ n))[0], rtol=1e-5)


def test_the_stack_yaml_sets_them_for_both_engines(tmp_path):
    from tests.conftest import ROOT
    from wbc.errors import ConfigError
    from wbc.stack import load_stack

    base = (ROOT / "tasks" / "avoid.yaml").read_text().replace(
        "../robots/baxter.yaml", str(ROOT / "robots" / "baxter.yaml"))
    p = tmp_path / "s.yaml"
    p.write_text(base + "  damping_threshold: 0.03\n  damping_max: 0.04\n")
    s = load_stack(p)
    assert (s.solver.damping_threshold, s.solver.damping_max) == (0.03, 0.04)
    # the state: the native tick gets the same settings (the same command)
    q = s.robot.neutral()
    s.robot.update(q)
    s.pose.set_target(s.robot.ee_pose())
    elbow = s.robot.frame_pose(s.robot.frame_id("right_lower_elbow")).translation
    pairs = s.robot.capsules.closest_pairs((elbow + [0.0, 0.0, 0.12])[None], max_distance=0.3)
    s.use_engine("native")
    native = s.solve(q, pairs)
    s.use_engine("python")
    np.testing.assert_allclose(native, s.solve(q, pairs), atol=1e-9)
    for bad in ("-0.1", ".nan", ".inf"):
        p.write_text(base + f"  damping_threshold: {bad}\n")
        with pytest.raises(ConfigError, match="damping_threshold"):
            load_stack(p)


def test_a_light_regulariser_in_a_soft_level_is_not_taken_for_a_singularity():
    """placo's soft level: a 6 x 7 task and a posture of weight 1e-6 on every
    joint.  Weighted, the posture's directions have σ = 1e-3 < σ_0; the
    damping reads the rows unweighted (the identity: σ >= 1), so the level's
    answer is the plain weighted least squares."""
    rng = np.random.default_rng(12)
    J, b = rng.normal(size=(6, 7)), rng.normal(size=6)
    r = rng.normal(size=7)
    lv = [Level(parts=[(J, b, 1.0, None), (np.eye(7), r, 1e-6, np.eye(7))])]
    x = HierarchicalSolver(7).solve(lv, FREE)
    H = J.T @ J + 1e-6 * np.eye(7) + 1e-10 * np.eye(7)
    np.testing.assert_allclose(x, np.linalg.solve(H, J.T @ b + 1e-6 * r), atol=1e-9)
