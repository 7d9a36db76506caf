"""The self-motion's lead: acceleration feed-forward for joint position servos.

NOTES.md (A30) ends the controller with a position command ``θ_d``, sent with
``q'`` as the velocity feed-forward (:class:`wbc.transport.stages.Send`).  A
joint position servo (a PD with velocity feed-forward, as Baxter's joint
position mode and :mod:`wbc.world.servo`) then follows a command that moves at
constant speed within a few ms on every joint, but one that *accelerates* it
trails by about ``e = Kp⁻¹ M(q) q''`` (rad; ``Kp`` the servo's position gains,
N m/rad, ``M`` the joint-space inertia, kg m², ``q''`` rad/s²).  That trail is
not the same on every joint: Baxter's ``s0`` (Kp 200 N m/rad, carrying the
whole arm: ``M`` about 1.9 kg m² at the carry's posture) trails ~9 mrad per
rad/s², its wrist a twentieth of it.  So a
self-motion, ``q''`` in the null space of the EE Jacobian, which on paper leaves
the EE where it is, moves the measured EE: from behind the elbow at 0.3 m/s
(scenarios/approaches/behind.yaml) the avoidance swung ``s0`` at 1.2 rad/s,
braked it within 0.3 s as ``w0`` reached its reserve, and the EE went 7-9 mm
off its target along the carry on every partner.

:class:`SelfMotionLead` gives the servos that acceleration's torque ahead of
time, as a position offset added to the command sent::

    θ_sent = θ_d + Kp⁻¹ M(q) N q''_c,     N = I − J⁺ J,     q''_c = (q'_k − q'_{k−1}) / dt

``J`` is the EE frame's 6 x n Jacobian at the measured joints (world-aligned),
``J⁺`` its pseudo-inverse, ``q'_k`` the command's velocity this tick.  Only the
self-motion gets the lead: the EE's own accelerations (the carry, the
admittance's offset, which moves with the F/T samples) keep the trail they had,
which the carry's integral on the measured EE corrects; a lead on the whole
``q''_c`` followed the admittance's tick-to-tick changes and made the squeeze
ring (10-15 N of error, partners 1-4; docs/transport.md, "Session 11").  The
carry weights it by ``1 - β`` (A29: the repulsion's weight): the
avoidance's self-motion gets it, the posture recovery's in free space (β = 1;
slow, K_r = 1 1/s) does not; with it there, generalize's partner 2 went from
2.2 to 3.1 N at the lift-off.  ``θ_d`` itself is unchanged: the lead is not
integrated into the next tick's command.

``M`` is the controller's own model's (pinocchio's CRBA of the URDF: no rotor
inertia, no carried load), ``Kp`` the robot description's ``position_gains``
(Rethink's published gains for Baxter, robots/baxter.yaml).  Three bounds:
the torque asked for, ``M N q''``, stays within the URDF's effort limits (a
stack without an acceleration limit can step ``q'`` in one tick: ``q''`` of
hundreds of rad/s²) and the sent command within the model's joint limits,
each said once in the log when it acts; and the lead changes from one tick to
the next by at most ``v_max dt``, so that the command sent, ``θ_d`` (within
``v_max dt`` a tick, the stack's velocity limit) plus the lead, steps by at
most twice that (with ``a_max`` 8 rad/s², tasks/carry.yaml, an obstacle that
appears inside ``L_min`` took ``q''`` to the limit in one tick, and the lead,
~9 mrad per rad/s² on ``s0``, stepped the command by 2.6 ``v_max dt``).  Not
what ``θ_d``'s step leaves of ``v_max dt``: at the velocity limit that froze
the lead at a stale value, and in the separation supervisor's stop
(``tests/transport/test_supervisor.py``, the repulsion at its maximum) the
squeeze went 5.4 N off.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

import numpy as np
import pinocchio as pin

from wbc.errors import ConfigError
from wbc.robot.model import RobotModel


class SelfMotionLead:
    """``lead(q, q_cmd, dq_cmd, weight)``: the position offset (rad, the model's
    velocity space) to add to this tick's command; see the module docstring.

    ``gains``: the servos' position gains by joint name (N m/rad), one for every
    controlled joint; ``dt``: the control period (s).  ``say``: where the
    one-time notes go (the carry's log)."""

    def __init__(self, model: RobotModel, gains: Mapping[str, float], dt: float,
                 frame_id: int | None = None, say: Callable[[str], None] | None = None
                 ) -> None:
        if model.floating_joint is not None:
            raise ConfigError("the self-motion's lead is for a fixed-base arm (a free-flyer "
                              "has no position servo)", field="position_gains",
                              value=model.floating_joint)
        missing = [j for j in model.joint_names if j not in gains]
        if missing:
            raise ConfigError(f"the self-motion's lead needs every controlled joint's servo "
                              f"gain; missing: {', '.join(missing)}", field="position_gains",
                              value=sorted(gains))
        if model.model.nq != model.model.nv:
            raise ConfigError("the self-motion's lead needs one coordinate per joint (no "
                              "continuous or spherical joint)", field="position_gains",
                              value=model.model.nq)
        if not dt > 0:
            raise ValueError(f"dt must be > 0 s, got {dt}")
        fid = model.ee_frame_id if frame_id is None else frame_id
        if fid is None:
            raise ConfigError("the self-motion's lead needs the robot's EE frame",
                              field="ee_frame", value=None)
        self.model = model.model
        self.data = self.model.createData()
        self.frame_id = int(fid)
        self.kp = np.array([float(gains[j]) for j in model.joint_names])
        if not np.all(np.isfinite(self.kp) & (self.kp > 0)):
            raise ConfigError("servo position gains must be finite and > 0 N m/rad",
                              field="position_gains", value=dict(gains))
        self.dt = float(dt)
        self.lo, self.hi = model.limits.q_min, model.limits.q_max
        #: rad/s, the joints' velocity limits: the lead changes by at most v_max dt a tick
        self.v_max = np.asarray(model.limits.v_max, dtype=float)
        effort = np.asarray(self.model.effortLimit, dtype=float)
        self.effort = np.where(np.isfinite(effort) & (effort > 0), effort, np.inf)
        self.say = say or (lambda _msg: None)
        self._dq: np.ndarray | None = None
        self._said: set[str] = set()
        #: the last lead sent (rad), for the log and the tests
        self.last = np.zeros(self.model.nv)

    def reset(self) -> None:
        """Forget the previous command (a stop, a fault): the next tick has no lead."""
        self._dq = None
        self.last = np.zeros(self.model.nv)

    def acceleration_lead(self, q: np.ndarray, ddq: np.ndarray) -> np.ndarray:
        """``Kp⁻¹ M(q) N(q) q''`` (rad) for a command acceleration ``ddq`` (rad/s²)
        at the joints ``q`` (rad)."""
        m, d = self.model, self.data
        J = pin.computeFrameJacobian(m, d, q, self.frame_id, pin.LOCAL_WORLD_ALIGNED)
        a = ddq - np.linalg.pinv(J, rcond=1e-6) @ (J @ ddq)
        M = pin.crba(m, d, q)
        M = np.triu(M) + np.triu(M, 1).T
        tau = M @ a
        cut = np.clip(tau, -self.effort, self.effort)
        if not np.array_equal(cut, tau):
            self._note("servo lead: its torque cut at the URDF effort limits")
        return cut / self.kp

    def __call__(self, q: np.ndarray, q_cmd: np.ndarray, dq_cmd: np.ndarray,
                 weight: float = 1.0) -> np.ndarray:
        """The lead for this tick (rad): ``q`` the measured joints, ``q_cmd`` the
        command θ_d and ``dq_cmd`` its velocity (rad/s), the lead scaled by
        ``weight`` (in [0, 1]; the carry's ``1 - β``).  Zero on the first tick
        after a :meth:`reset`, or when an input is not finite."""
        dq = np.asarray(dq_cmd, dtype=float)
        prev, self._dq = self._dq, dq.copy()
        q = np.asarray(q, dtype=float)
        q_cmd = np.asarray(q_cmd, dtype=float)
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(dq))
                and np.all(np.isfinite(q_cmd))):
            self.last = np.zeros(self.model.nv)
            return self.last
        w = min(max(float(weight), 0.0), 1.0) if np.isfinite(weight) else 0.0
        lead = np.zeros(self.model.nv)
        if prev is not None and w > 0.0:
            lead = w * self.acceleration_lead(q, (dq - prev) / self.dt)
            if not np.all(np.isfinite(lead)):
                lead = np.zeros(self.model.nv)
        # the lead changes by at most v_max dt a tick: with θ_d's own step (within
        # v_max dt, the stack's velocity limit) the command sent steps by at most
        # 2 v_max dt (not said: it acts in the obstacle carries, as the stack's own
        # acceleration limit does, unsaid)
        room = self.v_max * self.dt
        lead = np.clip(lead, self.last - room, self.last + room)
        sent = np.clip(q_cmd + lead, self.lo, self.hi)
        if not np.array_equal(sent, q_cmd + lead):
            self._note("servo lead: cut at a joint limit (the command sent stays within the "
                       "model's limits)")
        self.last = sent - q_cmd
        return self.last

    def _note(self, message: str) -> None:
        if message not in self._said:
            self._said.add(message)
            self.say(message)
