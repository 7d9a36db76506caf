"""The EE pad and its force/torque sensor, sampled at 50 Hz with noise and bias.

NOTES.md sections 2 and 5: "force sensor at the EE (0.02 s sampling)"; the
admittance law regulates the squeeze along one axis.  Here:

- **The pad** is a plate (``robot.pad.size``, default 10 x 10 x 1 cm, 50 g) in
  its own body ``ee_pad``, welded to the EE frame (``right_gripper``) with the
  same origin and axes.  Its contact face is at ``z = size[2]`` in the EE frame.
- **The squeeze axis** is the EE frame's z axis, the pad's outward normal: it
  points from the robot into the box, towards the partner.
- **The sensor** is MuJoCo's ``force``/``torque`` pair at the site ``ft_sensor``
  (the EE frame), i.e. the wrench transmitted between the pad and the arm.  We
  report it as the wrench the *environment* exerts on the pad, in the EE frame,
  torque about its origin, after removing the pad's own weight (the tool-load
  compensation a real F/T setup is configured with).  Squeezing the box gives
  ``f_z < 0``; ``WrenchSample.squeeze = -f_z``.
- **Noise and bias are added by us** (MuJoCo's sensor ``noise`` attribute is not
  applied by the engine): white Gaussian noise per axis (default 0.1 N, 0.005 N m,
  the order of a strain-gauge 6-axis sensor at 50 Hz) and a constant bias
  (given, or drawn from the scenario seed within +-0.5 N, +-0.02 N m: what a tare
  removes).  Samples every 1/``rate`` s (50 Hz); during ``dropouts`` no new
  sample arrives (the controller sees the last one go stale).
- **Anti-aliasing** (``averaging`` s, default 0: off; 0.01 in the scenario
  files): each sample is the mean of the wrench over the last ``averaging`` s
  (0.01: the 5 physics steps up to the sampling step), as a strain-gauge F/T
  that digitises far faster
  than it reports and low-passes before it decimates.  A point sample of
  MuJoCo's contact force aliases its millisecond-scale jumps (the box's
  contact with its stand switching between one and two points as it pivots on
  an edge: +-1-1.5 N on the pad within a few ms) into the 50 Hz samples.  The
  mean over ``n`` steps delays the sample by ``(n - 1) dt / 2``.  The world
  feeds the window's steps with :meth:`FTSensor.accumulate`; noise is added
  once, to the reported sample.  docs/world.md section 7 has what 10 ms does
  to the carry.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from wbc.interface import WrenchSample

if TYPE_CHECKING:
    import mujoco

    from wbc.config.scenario import FTSensorConfig, PadConfig
    from wbc.world.mjcf import Mjcf

PAD_BODY = "ee_pad"
PAD_GEOM = "ee_pad"
FT_SITE = "ft_sensor"


def add_pad(mjcf: Mjcf, ee_body: str, pad: PadConfig, gravcomp: float = 1.0) -> None:
    """Write the pad body, its geom, the sensor site and the force/torque sensors
    (``gravcomp``: the share of the pad's weight the arm's gravity model knows)."""
    from wbc.world.mjcf import GROUP_ROBOT_VISUAL, PAD, contact_attrs

    sx, sy, sz = pad.size
    parent = mjcf.find("body", ee_body)
    body = mjcf.add(parent, "body", name=PAD_BODY, pos=[0, 0, 0], gravcomp=gravcomp or None)
    mjcf.add(body, "inertial", pos=[0, 0, sz / 2], mass=pad.mass,
             diaginertia=[pad.mass * (sy ** 2 + sz ** 2) / 12, pad.mass * (sx ** 2 + sz ** 2) / 12,
                          pad.mass * (sx ** 2 + sy ** 2) / 12])
    mjcf.add(body, "geom", name=PAD_GEOM, type="box", size=[sx / 2, sy / 2, sz / 2],
             pos=[0, 0, sz / 2], rgba=(0.15, 0.15, 0.15, 1.0), group=GROUP_ROBOT_VISUAL,
             **contact_attrs(PAD))
    mjcf.add(body, "site", name=FT_SITE, pos=[0, 0, 0], size=[0.005])
    mjcf.add(mjcf.sensor, "force", name="ft_force", site=FT_SITE)
    mjcf.add(mjcf.sensor, "torque", name="ft_torque", site=FT_SITE)


class FTSensor:
    """The sensor at run time: true wrench, and noisy biased samples at its rate."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, cfg: FTSensorConfig,
                 frame: str, rng: np.random.Generator) -> None:
        import mujoco

        self.m, self.d, self.cfg, self.frame = model, data, cfg, frame
        self.rng = rng
        sf = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, "ft_force")
        st = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, "ft_torque")
        self.adr_f = int(model.sensor_adr[sf])
        self.adr_t = int(model.sensor_adr[st])
        self.site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, FT_SITE)
        body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, PAD_BODY)
        self.pad_mass = float(model.body_mass[body])
        self.pad_com = model.body_ipos[body].copy()        # in the pad (= sensor) frame
        self.gravity = model.opt.gravity.copy()
        bf, bt = cfg.bias_range
        self.force_bias = (np.asarray(cfg.force_bias, float) if cfg.force_bias is not None
                           else rng.uniform(-bf, bf, 3))
        self.torque_bias = (np.asarray(cfg.torque_bias, float) if cfg.torque_bias is not None
                            else rng.uniform(-bt, bt, 3))
        self.seq = -1
        self.latest: WrenchSample | None = None
        self._sum_f = np.zeros(3)     # the anti-aliasing window's sums and count
        self._sum_t = np.zeros(3)
        self._n = 0

    def true_wrench(self) -> tuple[np.ndarray, np.ndarray]:
        """Noise-free wrench of the environment on the pad (N, N m), sensor frame,
        from the data's current sensor values (call ``mj_forward`` first for the
        current state)."""
        # MuJoCo: the force the parent body (the arm) exerts on the pad subtree,
        # expressed in the site frame.  At rest it balances the pad's weight and
        # the contacts: f_arm + m g + f_env = 0.
        f_arm = self.d.sensordata[self.adr_f:self.adr_f + 3]
        t_arm = self.d.sensordata[self.adr_t:self.adr_t + 3]
        R = self.d.site_xmat[self.site].reshape(3, 3)
        g_local = R.T @ (self.pad_mass * self.gravity)
        f_env = -f_arm - g_local
        t_env = -t_arm - np.cross(self.pad_com, g_local)
        return f_env, t_env

    def accumulate(self) -> None:
        """Add the data's current true wrench to the next sample's average (the
        world calls it at each physics step of the window before a sample; the
        sample itself adds the step it is taken at)."""
        f, tau = self.true_wrench()
        self._sum_f += f
        self._sum_t += tau
        self._n += 1

    def dropped(self, t: float) -> bool:
        return any(a <= t < b for a, b in self.cfg.dropouts)

    def sample(self, t: float) -> WrenchSample | None:
        """Take a sample at time ``t`` (s) unless the sensor is in a dropout: the
        mean of the wrench accumulated since the last sample and the current
        one, plus bias and noise."""
        if self.dropped(t):
            self._discard()
            return None
        self.accumulate()
        f, tau = self._sum_f / self._n, self._sum_t / self._n
        self._discard()
        f = f + self.force_bias + self.rng.normal(0.0, self.cfg.force_noise, 3)
        tau = tau + self.torque_bias + self.rng.normal(0.0, self.cfg.torque_noise, 3)
        self.seq += 1
        self.latest = WrenchSample(t=t, seq=self.seq, force=f, torque=tau, frame=self.frame)
        return self.latest

    def _discard(self) -> None:
        self._sum_f[:] = 0.0
        self._sum_t[:] = 0.0
        self._n = 0
