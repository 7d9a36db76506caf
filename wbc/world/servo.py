"""Baxter-like joint position mode: PD servos with gravity compensation and torque limits.

NOTES.md section 3 ends with the command sent to a position-controlled arm,
``theta_d = theta + q' dt`` (A30).  On Baxter that command goes to the joint
position mode; this module is the simulated equivalent.  Per controlled joint::

    tau = Kp (q_sp - q) + Kd (dq_ff - dq) - b dq + g(q),   |tau_actuators| <= tau_max

- ``q_sp``: the commanded target, clipped to the joint limits, applied after a
  transport delay (``command_delay``), held between commands (zero-order hold),
  and moved towards the target no faster than ``speed_ratio`` times the URDF's
  velocity limit (so a jump in the command is a fast move, not an impulse);
- ``dq_ff``: the optional velocity feed-forward (clipped to the velocity limit;
  zero if not given);
- ``b``: the URDF's joint damping (0.7 N m s/rad on Baxter);
- ``g(q)``: gravity compensation of the arm's own links and tool
  (``gravity_compensation`` = 1: exact for the model; a carried load is *not*
  compensated, as on the real robot), routed through the actuators so that the
  **URDF torque limits** (50 N m for s0-e1, 15 N m for w0-w2) clamp the total;
- ``armature``: reflected rotor inertia (not in the URDF; assumed).

Gains (MuJoCo ``position`` + ``velocity`` actuators, integrated implicitly) and
the ramp lag (a target moving at constant speed is trailed by ``lag`` seconds):

======== ========== ============ ========== ================ ===============
joint    Kp N m/rad Kd N m s/rad armature   lag, documented  lag, measured
======== ========== ============ ========== ================ ===============
s0       200        40           0.10       0.208 s          0.211 s
s1       800        73           0.10       0.096 s          0.100 s
e0       300        28           0.05       0.100 s          0.104 s
e1       500        32           0.05       0.069 s          0.073 s
w0       200        6.8          0.01       0.041 s          0.045 s
w1       100        5.1          0.01       0.062 s          0.066 s
w2       100        3.6          0.01       0.047 s          0.051 s
======== ========== ============ ========== ================ ===============

``Kp`` are the joint position gains of Rethink Robotics' own Baxter simulator
(``baxter_sim_hardware/config/baxter_sim_controllers.yaml``); ``Kd`` give a
damping ratio of ~0.8 at the reference posture's joint-space inertia.  The
documented lag (:meth:`JointServo.lag`) is ``(Kd + b)/Kp + command_delay``;
measured with commands at 100 Hz (0.1 rad/s ramp, ``tests/world/test_servo.py``)
it is 4-5 ms more: the zero-order hold of a 10 ms command period.  With the
velocity feed-forward the ramp lag drops to ~9 ms on every joint (the 4 ms
transport delay plus half the command period).

Consequence for the controller (NOTES.md A30): a command re-anchored on the
*measured* angle every tick, ``theta_d = theta + q' dt`` without feed-forward,
turns this stiff-but-compliant servo into a weak velocity source (the target
is only ``q' dt`` ahead) that sags under load.  Send ``q'`` as the velocity
feed-forward, or integrate the command (``theta_d += q' dt``).
"""

from __future__ import annotations

import math
from collections import deque
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    import mujoco

    from wbc.config.scenario import ServoConfig
    from wbc.robot.model import RobotModel
    from wbc.world.mjcf import Mjcf, RobotParts

#: defaults by Baxter joint (suffix of the joint name): Kp (N m/rad), Kd (N m s/rad),
#: armature (kg m^2)
BAXTER_KP = {"s0": 200.0, "s1": 800.0, "e0": 300.0, "e1": 500.0, "w0": 200.0, "w1": 100.0,
             "w2": 100.0}
BAXTER_KD = {"s0": 40.0, "s1": 73.0, "e0": 28.0, "e1": 32.0, "w0": 6.8, "w1": 5.1, "w2": 3.6}
BAXTER_ARMATURE = {"s0": 0.10, "s1": 0.10, "e0": 0.05, "e1": 0.05, "w0": 0.01, "w1": 0.01,
                   "w2": 0.01}


def _default(table: dict[str, float], joint: str) -> float | None:
    return table.get(joint.rsplit("_", 1)[-1])


def servo_gains(joints: list[str], cfg: ServoConfig, source: object = None
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(Kp, Kd, armature)`` per joint: the scenario's values, else Baxter's defaults."""
    from wbc.errors import ConfigError

    out = []
    for name, table, given in (("kp", BAXTER_KP, cfg.kp), ("kd", BAXTER_KD, cfg.kd),
                               ("armature", BAXTER_ARMATURE, cfg.armature)):
        for k in given:
            if k not in joints:
                raise ConfigError(f"not a controlled joint (known: {joints})", file=source,
                                  field=f"robot.servo.{name}.{k}", value=k)
        vals = []
        for j in joints:
            v = given.get(j, _default(table, j))
            if v is None:
                raise ConfigError("no default gain for this joint: give it", file=source,
                                  field=f"robot.servo.{name}.{j}", value=None)
            vals.append(v)
        out.append(np.array(vals, dtype=float))
    return out[0], out[1], out[2]


def add_servo(mjcf: Mjcf, parts: RobotParts, cfg: ServoConfig, source: object = None) -> None:
    """Write the servo actuators, armature, torque limits and gravity compensation."""
    kp, kd, arm = servo_gains(parts.joints, cfg, source)
    for i, j in enumerate(parts.joints):
        el = mjcf.find("joint", j)
        el.set("armature", repr(float(arm[i])))
        if math.isfinite(parts.effort[i]):
            el.set("actuatorfrcrange", f"{-float(parts.effort[i])!r} {float(parts.effort[i])!r}")
        el.set("actuatorgravcomp", "true")
        mjcf.add(mjcf.actuator, "position", name=f"servo_p/{j}", joint=j, kp=float(kp[i]))
        mjcf.add(mjcf.actuator, "velocity", name=f"servo_v/{j}", joint=j, kv=float(kd[i]))
    if cfg.gravity_compensation > 0:
        for link in parts.moving_links:
            mjcf.find("body", link).set("gravcomp", repr(float(cfg.gravity_compensation)))


class JointServo:
    """The servo at run time: command queue, set-point limiter, timeout, state."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, parts: RobotParts,
                 cfg: ServoConfig, robot: RobotModel, timestep: float,
                 position_noise: float = 0.0, velocity_noise: float = 0.0,
                 rng: np.random.Generator | None = None) -> None:
        import mujoco

        self.m, self.d = model, data
        self.cfg = cfg
        self.joints = list(parts.joints)
        jid = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in self.joints]
        self.qadr = np.array([model.jnt_qposadr[j] for j in jid])
        self.vadr = np.array([model.jnt_dofadr[j] for j in jid])
        self.act_p = np.array([mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR,
                                                 f"servo_p/{j}") for j in self.joints])
        self.act_v = np.array([mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR,
                                                 f"servo_v/{j}") for j in self.joints])
        self.kp = model.actuator_gainprm[self.act_p, 0].copy()
        self.kd = model.actuator_gainprm[self.act_v, 0].copy()
        self.damping = model.dof_damping[self.vadr].copy()
        self.q_min, self.q_max = robot.limits.q_min.copy(), robot.limits.q_max.copy()
        self.v_max = robot.limits.v_max.copy()
        self.v_sp = self.v_max * cfg.speed_ratio
        self.dt = timestep
        self.delay_steps = int(round(cfg.command_delay / timestep))
        self.position_noise, self.velocity_noise = position_noise, velocity_noise
        self.rng = rng or np.random.default_rng(0)
        self._queue: deque[tuple[int, np.ndarray, np.ndarray]] = deque()
        q = self.q()
        self.q_cmd = q.copy()
        self.dq_ff = np.zeros(len(q))
        self.q_sp = q.copy()
        self._t_sp = 0.0
        self.t_last_command: float | None = None
        self.timed_out = False
        self._settled = True           # the set-point has reached the command
        #: injected faults by joint index: ("stuck", q held) or ("lag", time constant s)
        self.faults: dict[int, tuple[str, float]] = {}
        self.write()

    # ------------------------------------------------------------------ state
    def q(self) -> np.ndarray:
        """True joint positions (rad)."""
        return self.d.qpos[self.qadr].copy()

    def dq(self) -> np.ndarray:
        """True joint velocities (rad/s)."""
        return self.d.qvel[self.vadr].copy()

    def measured(self) -> tuple[np.ndarray, np.ndarray]:
        """Encoder readings: true state plus the configured white noise."""
        q, dq = self.q(), self.dq()
        if self.position_noise > 0:
            q += self.rng.normal(0.0, self.position_noise, len(q))
        if self.velocity_noise > 0:
            dq += self.rng.normal(0.0, self.velocity_noise, len(dq))
        return q, dq

    def set_state(self, q: np.ndarray) -> None:
        """Place the arm at ``q`` (rad) at rest, with the servo holding it."""
        self.d.qpos[self.qadr] = q
        self.d.qvel[self.vadr] = 0.0
        self.q_cmd = np.asarray(q, float).copy()
        self.q_sp = self.q_cmd.copy()
        self.dq_ff[:] = 0.0
        self._settled = True
        self.write()

    def lag(self) -> np.ndarray:
        """Documented ramp lag without feed-forward, per joint (s):
        ``(Kd + b)/Kp + command_delay``."""
        return (self.kd + self.damping) / self.kp + self.delay_steps * self.dt

    # --------------------------------------------------------------- commands
    def command(self, step: int, t: float, q_target: np.ndarray,
                dq_ff: np.ndarray | None = None) -> None:
        """Queue a command sent at physics step ``step`` (time ``t``)."""
        q = np.asarray(q_target, dtype=float).reshape(-1)
        if q.shape != (len(self.joints),):
            raise ValueError(f"q_target must have {len(self.joints)} values, got {q.shape}")
        if not np.all(np.isfinite(q)):
            raise ValueError(f"q_target must be finite, got {q}")
        if dq_ff is None:
            v = np.zeros_like(q)
        else:
            v = np.asarray(dq_ff, dtype=float).reshape(-1)
            if v.shape != q.shape or not np.all(np.isfinite(v)):
                raise ValueError(f"dq_ff must be {len(q)} finite values, got {dq_ff}")
        q = np.clip(q, self.q_min, self.q_max)
        v = np.clip(v, -self.v_max, self.v_max)
        self._queue.append((step + self.delay_steps, q, v))
        self.t_last_command = t

    def next_release(self) -> int | None:
        """Physics step at which the next queued command takes effect."""
        return self._queue[0][0] if self._queue else None

    def release(self, step: int, t: float) -> None:
        """Apply every queued command due at ``step``."""
        changed = False
        while self._queue and self._queue[0][0] <= step:
            _, self.q_cmd, self.dq_ff = self._queue.popleft()
            changed = True
            self.timed_out = False
            self._settled = False
        if changed:
            self.tick(t)

    def set_fault(self, joint: int, fault: tuple[str, float] | None) -> None:
        """Inject a fault on joint index ``joint`` (:mod:`wbc.world.faults`):
        ``("stuck", _)`` holds its set-point where it is now, ``("lag", tau)``
        makes it follow the command through a first-order lag of ``tau`` s
        (both without velocity feed-forward); None clears it (the set-point
        then moves to the command at the set-point speed limit)."""
        if fault is None:
            self.faults.pop(joint, None)
        elif fault[0] == "stuck":
            self.faults[joint] = ("stuck", float(self.q_sp[joint]))
        elif fault[0] == "lag":
            if not fault[1] > 0:
                raise ValueError(f"a servo lag needs a time constant > 0 s, got {fault[1]}")
            self.faults[joint] = ("lag", float(fault[1]))
        else:
            raise ValueError(f"unknown servo fault {fault[0]!r} (stuck, lag)")
        self._settled = False

    def tick(self, t: float) -> bool:
        """Move the set-point, check the command timeout, write the actuators.
        Returns True when the timeout has just tripped."""
        tripped = False
        if (self.t_last_command is not None and not self.timed_out
                and t - self.t_last_command > self.cfg.command_timeout):
            self.timed_out = True
            self.dq_ff = np.zeros_like(self.dq_ff)
            tripped = True
            self._settled = False
        dt = max(t - self._t_sp, 0.0)
        self._t_sp = t
        if self._settled and not tripped and not self.faults:
            return False
        sp0 = self.q_sp.copy()
        gap = self.q_cmd - self.q_sp
        lim = self.v_sp * dt
        if np.all(np.abs(gap) <= lim):
            self.q_sp = self.q_cmd.copy()
            self._settled = True
        else:
            self.q_sp = self.q_sp + np.clip(gap, -lim, lim)
        for j, (kind, x) in self.faults.items():       # injected faults
            if kind == "stuck":
                self.q_sp[j] = x
            else:
                self.q_sp[j] = sp0[j] + (self.q_cmd[j] - sp0[j]) * (1.0 - math.exp(-dt / x))
            self._settled = False
        self.write()
        return tripped

    def write(self) -> None:
        self.d.ctrl[self.act_p] = self.q_sp
        ff = self.dq_ff
        if self.faults:
            ff = ff.copy()
            ff[list(self.faults)] = 0.0
        self.d.ctrl[self.act_v] = ff
