"""The self-motion's lead (wbc.control.servo_lead): ``Kp⁻¹ M N q''``.

Against independent references: the null space from scipy's SVD
(``scipy.linalg.null_space``), ``M`` from pinocchio's ABA (the inverse of the
CRBA the lead uses), and a PD servo simulated with the arm's forward
dynamics, where the lead must take away the trail a self-motion puts on the EE.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
import scipy.linalg

from tests.conftest import ROOT, random_q
from wbc.control.servo_lead import SelfMotionLead
from wbc.errors import ConfigError
from wbc.robot import load_robot


@pytest.fixture()
def arm():
    return load_robot(ROOT / "robots" / "baxter.yaml")


def _lead(arm, dt: float = 0.01, **kw) -> SelfMotionLead:
    return SelfMotionLead(arm, arm.config.position_gains, dt, **kw)


def _jacobian(arm, q):
    arm.update(q)
    return arm.frame_jacobian(arm.ee_frame_id, pin.LOCAL_WORLD_ALIGNED)


def _inertia(arm, q):
    """M(q) as the inverse of pinocchio's ABA: column k is ABA(q, 0, e_k) with no
    gravity, inverted (an independent path from the CRBA)."""
    m = pin.Model(arm.model)
    m.gravity.linear[:] = 0.0
    d = m.createData()
    Minv = np.column_stack([pin.aba(m, d, q, np.zeros(m.nv), e) for e in np.eye(m.nv)])
    return np.linalg.inv(Minv)


def test_a_self_motion_gets_kp_inverse_m_times_its_acceleration(arm):
    lead, rng = _lead(arm), np.random.default_rng(0)
    kp = np.array([arm.config.position_gains[j] for j in arm.joint_names])
    for _ in range(10):
        q = random_q(arm, rng)
        n = scipy.linalg.null_space(_jacobian(arm, q))       # 7 x 1 on a 7-DOF arm
        ddq = n @ rng.normal(size=n.shape[1]) * 3.0
        np.testing.assert_allclose(lead.acceleration_lead(q, ddq), _inertia(arm, q) @ ddq / kp,
                                   atol=1e-9)


def test_an_acceleration_of_the_ee_itself_gets_no_lead(arm):
    lead, rng = _lead(arm), np.random.default_rng(1)
    for _ in range(10):
        q = random_q(arm, rng)
        J = _jacobian(arm, q)
        ddq = np.linalg.lstsq(J, rng.normal(size=6), rcond=None)[0]   # in J's row space
        assert np.max(np.abs(lead.acceleration_lead(q, ddq))) < 1e-10


def test_the_lead_is_the_command_acceleration_from_tick_to_tick(arm):
    dt, rng = 0.01, np.random.default_rng(2)
    lead = _lead(arm, dt)
    q = random_q(arm, rng, 0.5)
    dq0 = rng.normal(size=7) * 0.1
    assert not lead(q, q, dq0).any()                      # the first tick: no previous one
    dq1 = dq0 + rng.normal(size=7) * 0.05
    np.testing.assert_allclose(lead(q, q, dq1), lead.acceleration_lead(q, (dq1 - dq0) / dt),
                               atol=1e-12)
    lead(q, q, dq0)
    np.testing.assert_allclose(lead(q, q, dq1, weight=0.3),       # weighted (the carry: 1 - β)
                               0.3 * lead.acceleration_lead(q, (dq1 - dq0) / dt), atol=1e-12)
    lead(q, q, dq0)
    assert not lead(q, q, dq1, weight=0.0).any()
    lead.reset()
    assert not lead(q, q, dq1).any()
    assert not lead(np.full(7, np.nan), q, dq1).any()    # broken encoders: no lead


def test_the_sent_command_stays_within_the_joint_limits_and_says_so_once(arm):
    said = []
    lead = _lead(arm, say=said.append)
    rng = np.random.default_rng(3)
    kp = np.array([arm.config.position_gains[j] for j in arm.joint_names])
    for _ in range(20):
        q = random_q(arm, rng, 0.5)
        top = arm.limits.q_max - 1e-4
        n = scipy.linalg.null_space(_jacobian(arm, q))[:, 0]
        lead.reset()
        lead(q, top, np.zeros(7))
        out = lead(q, top, n * 5.0)            # 500 rad/s² of self-motion in one tick
        assert np.all(top + out <= arm.limits.q_max + 1e-12)
        assert np.all(top + out >= arm.limits.q_min - 1e-12)
        # ... and no more torque than the URDF's effort limits
        assert np.all(np.abs(out) * kp <= arm.model.effortLimit + 1e-9)
    assert len(said) == 2                       # each bound said once, over the 20 states
    assert any("effort limits" in s for s in said) and any("joint limit" in s for s in said)


def test_the_lead_changes_by_at_most_v_max_dt_a_tick(arm):
    """A self-motion's acceleration that steps from 0 to 40 rad/s² and stays:
    the lead it asks for is ~4x what one tick of v_max dt allows on s0.  The
    lead changes by at most v_max dt every tick (so θ_d + lead, with θ_d
    itself within v_max dt, steps by at most twice that), reaches the full
    ``Kp⁻¹ M N q''`` within a few ticks and keeps it."""
    rng = np.random.default_rng(11)
    q = arm.q_ref.copy()
    n = scipy.linalg.null_space(_jacobian(arm, q))[:, 0]
    dt = 0.01
    lead = _lead(arm, dt)
    step = arm.limits.v_max * dt
    full = lead.acceleration_lead(q, 40.0 * n)
    assert np.max(np.abs(full) / step) > 3.0             # the bound has to act
    theta, out_prev, dq = q.copy(), np.zeros(7), np.zeros(7)
    for k in range(40):
        dq = dq + (40.0 * n * dt if k > 0 else 0.0)
        theta = theta + rng.uniform(-1.0, 1.0, 7) * step      # θ_d within v_max dt
        out = lead(q, theta, dq)
        assert np.all(np.abs(out - out_prev) <= step + 1e-12)
        out_prev = out
    np.testing.assert_allclose(out, full, atol=1e-9)       # there, and kept


def test_a_pd_servo_trails_a_self_motion_at_the_ee_and_the_lead_takes_it_away(arm):
    """A PD servo with velocity feed-forward (Kp, Kd = 2 sqrt(Kp M_jj), no
    gravity), the arm's forward dynamics by ABA at 1 ms, follows a self-motion
    command: its acceleration ramps up and down over 0.3 s.  The EE of the
    measured joints goes off the commanded EE's by the joints' unequal trail;
    with the lead it stays within a quarter of that."""
    m = pin.Model(arm.model)
    m.gravity.linear[:] = 0.0
    d = m.createData()
    kp = np.array([arm.config.position_gains[j] for j in arm.joint_names])
    q0 = arm.q_ref.copy()
    kd = 2.0 * np.sqrt(kp * np.diag(pin.crba(m, d, q0)))
    dt_c, dt_s = 0.01, 0.001
    lead = _lead(arm, dt_c)

    def run(with_lead: bool) -> float:
        lead.reset()
        qd, vd = q0.copy(), np.zeros(7)          # the command (integrated self-motion)
        q, v = q0.copy(), np.zeros(7)
        worst = 0.0
        for k in range(40):
            t = k * dt_c
            n = scipy.linalg.null_space(_jacobian(arm, qd))[:, 0]
            n *= np.sign(n[0]) if n[0] != 0 else 1.0
            acc = 6.0 * np.sin(np.pi * t / 0.3) if t < 0.3 else 0.0      # rad/s², along n
            vd_new = vd + acc * n * dt_c
            qd_new = qd + vd_new * dt_c
            sp = qd_new + (lead(q, qd_new, vd_new) if with_lead else 0.0)
            for _ in range(int(round(dt_c / dt_s))):
                tau = kp * (sp - q) + kd * (vd_new - v)
                a = pin.aba(m, d, q, v, tau)
                v = v + a * dt_s
                q = q + v * dt_s
            qd, vd = qd_new, vd_new
            arm.update(qd)
            p_cmd = arm.ee_pose().translation.copy()
            arm.update(q)
            worst = max(worst, float(np.linalg.norm(arm.ee_pose().translation - p_cmd)))
        return worst

    without, with_ = run(False), run(True)
    assert without > 1e-3                       # the trail is there (mm) ...
    assert with_ < 0.25 * without              # ... and the lead takes most of it away


def test_a_robot_without_every_gain_or_with_a_free_flyer_is_refused(arm):
    gains = dict(arm.config.position_gains)
    gains.pop("right_w2")
    with pytest.raises(ConfigError, match="right_w2") as e:
        SelfMotionLead(arm, gains, 0.01)
    assert e.value.field == "position_gains"
    talos = load_robot(ROOT / "robots" / "talos.yaml")
    with pytest.raises(ConfigError, match="fixed-base"):
        SelfMotionLead(talos, {j: 100.0 for j in talos.joint_names}, 0.01)


@pytest.mark.parametrize("gains, words", [
    ({"right_s9": 100.0}, "position_gains.right_s9"),
    ({"right_s0": -1.0}, "position_gains"),
])
def test_a_bad_gain_in_the_robot_file_names_the_field(tmp_path, gains, words):
    import yaml

    doc = yaml.safe_load((ROOT / "robots" / "baxter.yaml").read_text())
    doc["position_gains"] = gains
    doc["urdf"] = doc["urdf"]
    p = tmp_path / "robot.yaml"
    p.write_text(yaml.safe_dump(doc))
    with pytest.raises(ConfigError) as e:
        load_robot(p)
    assert words in str(e.value)
