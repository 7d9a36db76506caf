"""Robot kinematics on pinocchio: frame poses, frame Jacobians, point Jacobians.

The controller's own model of the robot.  It is built from a robot description
(:class:`wbc.config.robot.RobotConfig`): the URDF is loaded by pinocchio (with
a free-flyer root for a floating base) and reduced to the controlled joints,
the others locked at ``locked_pose``.  Any joint pinocchio builds may be
controlled: revolute, prismatic, continuous (``nq = 2``, ``nv = 1``), the
free-flyer (``nq = 7``, ``nv = 6``), spherical.  Configurations ``q`` have
``nq`` values and velocities ``q'`` ``nv``; :meth:`RobotModel.integrate` moves
along the configuration manifold.  All quantities are SI (m, rad, s) and,
unless said otherwise, in the world frame (the URDF root; for a floating base
the world frame the free-flyer moves in).
"""

from __future__ import annotations

import difflib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import NoReturn

import numpy as np
import pinocchio as pin

from wbc.config.loader import load_model
from wbc.config.robot import RobotConfig
from wbc.errors import ConfigError
from wbc.robot.capsules import CapsuleModel
from wbc.robot.resources import package_root, resolve_package_file

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
LOCAL = pin.ReferenceFrame.LOCAL


def _skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


@dataclass(frozen=True)
class JointLimits:
    """Joint limits of the controlled joints, one entry per velocity (``q'``) entry:
    positions (rad or m; -inf/inf where a joint has no range: continuous
    joints, the floating base) and velocities (rad/s or m/s; inf for the
    floating base).  Positions are bounds on :meth:`RobotModel.dof_positions`."""

    q_min: np.ndarray
    q_max: np.ndarray
    v_max: np.ndarray


@dataclass(frozen=True)
class JointInfo:
    """A controlled joint: its slots in ``q`` (``idx_q``, ``nq``) and in ``q'``
    (``idx_v``, ``nv``), pinocchio's joint kind (``JointModelRZ``,
    ``JointModelRUBX`` for a continuous joint, ``JointModelFreeFlyer``, ...)
    and whether it has a position range (a bounded 1-DOF joint)."""

    name: str
    idx_q: int
    nq: int
    idx_v: int
    nv: int
    kind: str
    bounded: bool


class RobotModel:
    """Kinematics of the controlled joints of one robot.

    Call :meth:`update` with the configuration ``q`` (``nq`` values) once per
    tick; the accessors then read pinocchio's cached data (forward kinematics,
    joint Jacobians, frame placements), so each costs a single pinocchio call.
    Velocities ``q'`` have ``nv`` values; ``nq != nv`` with continuous joints
    (cos, sin) and a floating base (position and quaternion): integrate with
    :meth:`integrate`, never ``q + q' dt``.
    """

    #: pinocchio's name of the free-flyer root joint of a floating base
    FLOATING_JOINT = "root_joint"

    def __init__(self, config: RobotConfig, source: str | Path | None = None) -> None:
        self.config = config
        self.source = str(source) if source is not None else None
        urdf, mesh_dirs = self._urdf_path(config)
        self.urdf_path = urdf
        self.mesh_dirs = mesh_dirs
        full = self._build_urdf(urdf, config.floating_base)
        self.full_model = full
        names = list(full.names)[1:]
        fb = self.FLOATING_JOINT if config.floating_base else None
        movable = [n for n in names if full.joints[full.getJointId(n)].nv > 0]
        if config.controlled_joints == "all":
            controlled = set(movable)
        else:
            controlled = set(config.controlled_joints)
            for i, j in enumerate(config.controlled_joints):
                if j not in names:
                    self._err(f"joint not in the URDF {urdf.name}{_close(j, movable)}",
                              f"controlled_joints[{i}]", j)
        if fb is not None:
            controlled.add(fb)
        for k in config.locked_pose:
            if k not in names:
                self._err(f"joint not in the URDF {urdf.name}{_close(k, names)}",
                          f"locked_pose.{k}", k)
            if k == fb:
                self._err("the floating base is always controlled (it has no locked pose and "
                          "no limits)", f"locked_pose.{k}", k)
            if k in controlled:
                self._err("a controlled joint cannot be locked", f"locked_pose.{k}", k)
        q_full = pin.neutral(full)
        for k, v in config.locked_pose.items():
            jid = full.getJointId(k)
            jq = self._joint_value(full, jid, v, f"locked_pose.{k}")
            j = full.joints[jid]
            q_full[j.idx_q:j.idx_q + j.nq] = jq
        lock = [full.getJointId(n) for n in names if n not in controlled]
        self.model: pin.Model = pin.buildReducedModel(full, lock, q_full) if lock else full.copy()
        self.data: pin.Data = self.model.createData()
        self.q_full_locked = q_full
        self.nq: int = self.model.nq
        self.nv: int = self.model.nv
        #: the controlled joints, in pinocchio's order (the root joint first)
        self.joint_names: list[str] = list(self.model.names)[1:]
        self.joints: dict[str, JointInfo] = {}
        for n in self.joint_names:
            j = self.model.joints[self.model.getJointId(n)]
            lo = self.model.lowerPositionLimit[j.idx_q:j.idx_q + j.nq]
            hi = self.model.upperPositionLimit[j.idx_q:j.idx_q + j.nq]
            bounded = (j.nq == 1 and j.nv == 1 and n != fb and bool(np.all(np.isfinite(lo)))
                       and bool(np.all(np.isfinite(hi))))
            self.joints[n] = JointInfo(n, j.idx_q, j.nq, j.idx_v, j.nv, j.shortname(), bounded)
        #: the floating base's joint name, or None (fixed base)
        self.floating_joint: str | None = fb
        #: one name per velocity (``q'``) entry: the joint's, ``name:k`` for a
        #: joint with several
        self.dof_names: list[str] = []
        for n in self.joint_names:
            info = self.joints[n]
            self.dof_names += [n] if info.nv == 1 else [f"{n}:{k}" for k in range(info.nv)]
        # reduced-model order may differ from the YAML order: keep pinocchio's
        #: joint name -> its (first) index in ``q'``
        self.joint_index = {n: self.joints[n].idx_v for n in self.joint_names}
        #: ``q`` and ``q'`` line up one to one (every joint 1-DOF with nq = nv)
        self.euclidean = self.nq == self.nv and all(
            i.nq == 1 and i.nv == 1 for i in self.joints.values())
        bounded_v = [i.idx_v for i in self.joints.values() if i.bounded]
        self._bounded_v = np.array(bounded_v, dtype=int)
        self._bounded_q = np.array([i.idx_q for i in self.joints.values() if i.bounded], dtype=int)
        self._all_bounded = len(bounded_v) == self.nv

        self.frames: dict[str, str] = {}
        for alias, frame in config.frames.items():
            if not self.model.existFrame(frame):
                self._err(f"frame not in the URDF{_close(frame, self.frame_names())}",
                          f"frames.{alias}", frame)
        if config.ee_frame is not None and not self.model.existFrame(config.ee_frame):
            self._err(f"frame not in the URDF{_close(config.ee_frame, self.frame_names())}",
                      "ee_frame", config.ee_frame)
        #: named frames of interest: name -> URDF frame (``ee``: the EE frame)
        self.frames = dict(config.frames)
        if config.ee_frame is not None and "ee" not in self.frames \
                and not self.model.existFrame("ee"):
            self.frames["ee"] = config.ee_frame
        #: the EE frame's id (None: the robot names no EE frame)
        self.ee_frame_id: int | None = (self.model.getFrameId(config.ee_frame)
                                        if config.ee_frame is not None else None)

        self.recovery_indices = np.array(
            [self._joint_idx(j, f"recovery_joints[{i}]")
             for i, j in enumerate(config.recovery_joints)], dtype=int)
        lo, hi = self.model.lowerPositionLimit, self.model.upperPositionLimit
        if self.euclidean and self._all_bounded:
            self.q_ref = 0.5 * (lo + hi)
        else:   # the middle of each bounded joint's range, neutral elsewhere
            self.q_ref = pin.neutral(self.model)
            self.q_ref[self._bounded_q] = 0.5 * (lo[self._bounded_q] + hi[self._bounded_q])
        for k, v in config.reference_posture.items():
            self._joint_idx(k, f"reference_posture.{k}")
            info = self.joints[k]
            self.q_ref[info.idx_q:info.idx_q + info.nq] = self._joint_value(
                self.model, self.model.getJointId(k), v, f"reference_posture.{k}")
        v_max = self.model.velocityLimit.copy()
        free = np.zeros(self.nv, dtype=bool)
        if fb is not None:
            fj = self.joints[fb]
            free[fj.idx_v:fj.idx_v + fj.nv] = True
            v_max[free] = np.inf
        for k, v in config.velocity_limits.items():
            if k == fb:
                self._err("a floating base has no limits: its velocities are free variables",
                          f"velocity_limits.{k}", v)
            i = self._joint_idx(k, f"velocity_limits.{k}")
            v_max[i:i + self.joints[k].nv] = v
        for k in config.position_gains:
            self._joint_idx(k, f"position_gains.{k}")
        bad = ~free & (~np.isfinite(v_max) | (v_max <= 0))
        if np.any(bad):
            self._err("the URDF gives no finite velocity limit; set velocity_limits",
                      "velocity_limits", {self.dof_names[i]: float(v_max[i])
                                          for i in np.flatnonzero(bad)})
        if self.euclidean and self._all_bounded:
            q_min, q_max = lo.copy(), hi.copy()
        else:   # per velocity entry: a position range on bounded 1-DOF joints only
            q_min, q_max = np.full(self.nv, -np.inf), np.full(self.nv, np.inf)
            q_min[self._bounded_v] = lo[self._bounded_q]
            q_max[self._bounded_v] = hi[self._bounded_q]
        self.limits = JointLimits(q_min, q_max, v_max)

        links = {}
        for link, caps in config.collision.items():
            if not self.model.existFrame(link):
                self._err(f"link not in the URDF{_close(link, self.frame_names())}",
                          f"collision.{link}", link)
            links[link] = caps
        self.capsules = CapsuleModel.from_config(self.model, self.data, links)
        self._q = None

    # ------------------------------------------------------------------ loading
    def _err(self, msg: str, field: str, value: object) -> NoReturn:
        raise ConfigError(msg, file=self.source, field=field, value=value)

    def _joint_idx(self, name: str, field: str) -> int:
        if name not in self.joint_index:
            self._err(f"not a controlled joint of this robot{_close(name, self.joint_names)}",
                      field, name)
        return self.joint_index[name]

    def _build_urdf(self, urdf: Path, floating: bool) -> pin.Model:
        """pinocchio's model of the URDF (a free-flyer root when ``floating``); a
        file pinocchio cannot parse is a ConfigError naming it."""
        try:
            if floating:
                return pin.buildModelFromUrdf(str(urdf), pin.JointModelFreeFlyer())
            return pin.buildModelFromUrdf(str(urdf))
        except Exception as exc:  # pinocchio raises ValueError / RuntimeError / its own
            msg = " ".join(str(exc).split())[:300]
            raise ConfigError(f"the URDF cannot be parsed: {msg}", file=self.source,
                              field="urdf", value=str(urdf)) from None

    def joint_configuration(self, name: str, value: float | Sequence[float],
                            field: str = "value") -> np.ndarray:
        """The ``nq`` configuration values of the controlled joint ``name`` from a
        value as a YAML gives it: one number for a 1-DOF joint (rad or m; a
        continuous joint's angle), or the joint's ``nq`` values.  A bounded
        joint's value outside its limits is a :class:`ConfigError` on ``field``."""
        if name not in self.joints:
            raise ConfigError(f"not a controlled joint{_close(name, self.joint_names)}",
                              field=field, value=name)
        v = list(value) if isinstance(value, (list, tuple, np.ndarray)) else float(value)
        return self._joint_value(self.model, self.model.getJointId(name), v, field)

    def _joint_value(self, model: pin.Model, jid: int, value: float | list[float],
                     field: str) -> np.ndarray:
        """The ``nq`` configuration values of joint ``jid`` of ``model`` from a YAML
        value: one number for a 1-DOF joint (a continuous joint's angle becomes
        its (cos, sin) pair: pinocchio's integration from the neutral
        configuration), else its ``nq`` values; a bounded joint's value inside
        its limits."""
        j = model.joints[jid]
        if isinstance(value, list):
            if len(value) != j.nq:
                self._err(f"this joint ({j.shortname()}) needs {j.nq} configuration values",
                          field, value)
            return np.asarray(value, dtype=float)
        if j.nv != 1:
            self._err(f"this joint ({j.shortname()}) has {j.nv} degrees of freedom: give its "
                      f"{j.nq} configuration values as a list", field, value)
        lo = model.lowerPositionLimit[j.idx_q:j.idx_q + j.nq]
        hi = model.upperPositionLimit[j.idx_q:j.idx_q + j.nq]
        if j.nq == 1:
            if np.isfinite(lo[0]) and np.isfinite(hi[0]) and not lo[0] <= value <= hi[0]:
                self._err(f"outside the joint limits [{lo[0]:.4g}, {hi[0]:.4g}]", field, value)
            return np.array([float(value)])
        v = np.zeros(model.nv)
        v[j.idx_v] = value
        q = pin.integrate(model, pin.neutral(model), v)
        return q[j.idx_q:j.idx_q + j.nq]

    def _urdf_path(self, config: RobotConfig) -> tuple[Path, list[Path]]:
        src = config.urdf
        try:
            if src.package is not None:
                root = package_root(src.package)
                urdf = resolve_package_file(src.package, src.path)
                return urdf, [root / d for d in src.mesh_dirs]
        except ConfigError as exc:
            raise ConfigError(exc.reason, file=self.source, field=exc.field,
                              value=exc.value) from None
        base = config.base_dir or Path.cwd()
        f = (base / src.file).resolve()
        if not f.is_file():
            self._err("URDF file not found", "urdf.file", src.file)
        return f, [base / d for d in src.mesh_dirs] + [f.parent]

    # -------------------------------------------------------------- kinematics
    def neutral(self) -> np.ndarray:
        """The reference posture ``q_ref`` (``nq`` values: rad, m, quaternions)."""
        return self.q_ref.copy()

    def update(self, q: np.ndarray) -> None:
        """Forward kinematics, joint Jacobians and frame placements at ``q``."""
        pin.computeJointJacobians(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)
        self._q = q

    def integrate(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """``q ⊕ v``: the configuration reached from ``q`` by the displacement ``v``
        (``nv`` values, e.g. ``q' dt``) on the configuration manifold
        (``pin.integrate``; plainly ``q + v`` when every joint is 1-DOF with nq = nv)."""
        if self.euclidean:
            return q + v
        return pin.integrate(self.model, q, v)

    def difference(self, q0: np.ndarray, q1: np.ndarray) -> np.ndarray:
        """``q1 ⊖ q0`` (``nv`` values): the displacement from ``q0`` to ``q1``."""
        if self.euclidean:
            return q1 - q0
        return pin.difference(self.model, q0, q1)

    def dof_positions(self, q: np.ndarray) -> np.ndarray:
        """Per velocity entry, the position the joint position limits bound (rad or
        m): ``q`` itself when every joint is a bounded 1-DOF joint, else the
        values of the bounded joints and 0 where there is no range (continuous
        joints, the floating base: their limits are infinite)."""
        if self.euclidean and self._all_bounded:
            return q
        out = np.zeros(self.nv)
        out[self._bounded_v] = q[self._bounded_q]
        return out

    def random_configuration(self, rng: np.random.Generator, shrink: float = 0.9
                             ) -> np.ndarray:
        """A configuration with bounded joints uniform in their range (shrunk by
        ``shrink`` about its middle), continuous joints at any angle and the
        floating base at ``q_ref`` displaced by up to 0.1 m and 0.3 rad."""
        v = np.zeros(self.nv)
        for info in self.joints.values():
            i = info.idx_v
            if info.bounded:
                lo, hi = self.limits.q_min[i], self.limits.q_max[i]
                mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo) * shrink
                v[i] = mid + half * rng.uniform(-1.0, 1.0) - self.q_ref[info.idx_q]
            elif info.name == self.floating_joint:
                v[i:i + 3] = rng.uniform(-0.1, 0.1, 3)
                v[i + 3:i + 6] = rng.uniform(-0.3, 0.3, 3)
            else:
                v[i:i + info.nv] = rng.uniform(-np.pi, np.pi, info.nv)
        return self.integrate(self.q_ref, v)

    def frame_names(self) -> list[str]:
        """Every frame of the model (links, joints, URDF frames) and the named frames."""
        return list(self.frames) + [f.name for f in self.model.frames]

    @property
    def q(self) -> np.ndarray:
        if self._q is None:
            raise RuntimeError("RobotModel.update(q) must be called first")
        return self._q

    def frame_pose(self, frame_id: int) -> pin.SE3:
        """World pose of a frame (after :meth:`update`)."""
        return self.data.oMf[frame_id]

    def ee_pose(self) -> pin.SE3:
        """World pose of the EE frame (after :meth:`update`)."""
        if self.ee_frame_id is None:
            raise RuntimeError(f"the robot description {self.source or self.config.name} "
                               "names no ee_frame")
        return self.data.oMf[self.ee_frame_id]

    def frame_jacobian(self, frame_id: int, reference: pin.ReferenceFrame = LOCAL) -> np.ndarray:
        """6 x nv frame Jacobian ``[v; ω]`` in ``reference`` (after :meth:`update`)."""
        return pin.getFrameJacobian(self.model, self.data, frame_id, reference)

    def point_jacobian(self, frame_id: int, p_world: np.ndarray) -> np.ndarray:
        """3 x nv translational Jacobian of a point rigidly attached to a frame's link.

        ``p_world`` is the point's current world position (m); the result maps
        ``q'`` to the point's world velocity (m/s): ``J_p = J_v - [p - o]_x J_ω``
        with ``J_v, J_ω`` the world-aligned Jacobian at the frame origin ``o``.
        This is the ``J_o`` of (A19) (3 x 7 for one Baxter arm).
        """
        J = pin.getFrameJacobian(self.model, self.data, frame_id, LWA)
        r = p_world - self.data.oMf[frame_id].translation
        return J[:3] - _skew(r) @ J[3:]

    def points_jacobian(self, frame_ids: Sequence[int], p_world: np.ndarray) -> np.ndarray:
        """Batched :meth:`point_jacobian`: (P, 3, nv) for P points (P, 3) (m, world)."""
        model, data = self.model, self.data
        P = len(frame_ids)
        J = np.empty((P, 6, self.nv))
        o = np.empty((P, 3))
        for i, fid in enumerate(frame_ids):
            J[i] = pin.getFrameJacobian(model, data, fid, LWA)
            o[i] = data.oMf[fid].translation
        r = (p_world - o)[:, :, None]                       # (P, 3, 1)
        Jv, Jw = J[:, :3], J[:, 3:]
        # J_p = J_v - r x J_ω, column by column
        out = Jv.copy()
        out[:, 0] -= r[:, 1] * Jw[:, 2] - r[:, 2] * Jw[:, 1]
        out[:, 1] -= r[:, 2] * Jw[:, 0] - r[:, 0] * Jw[:, 2]
        out[:, 2] -= r[:, 0] * Jw[:, 1] - r[:, 1] * Jw[:, 0]
        return out

    def frame_id(self, name: str, field: str = "frame") -> int:
        """The pinocchio id of a frame: one of the named ``frames`` (``ee``: the EE
        frame) or any frame of the URDF.  A name that is neither is a
        :class:`ConfigError` naming ``field`` and the closest names."""
        name = self.frames.get(name, name)
        if not isinstance(name, str) or not self.model.existFrame(name):
            close = _close(str(name), self.frame_names())
            raise ConfigError(f"frame not in the robot model{close}", field=field, value=name)
        return self.model.getFrameId(name)


def _close(name: str, names: Sequence[str]) -> str:
    """``"; close matches: a, b"`` for the names most like ``name`` (difflib), or ""."""
    close = difflib.get_close_matches(name, list(dict.fromkeys(names)), n=4, cutoff=0.6)
    return f"; close matches: {', '.join(close)}" if close else ""


def load_robot(path: str | Path) -> RobotModel:
    """Load a robot description YAML and build its :class:`RobotModel`."""
    path = Path(path)
    cfg = load_model(RobotConfig, path)
    cfg.base_dir = path.resolve().parent
    return RobotModel(cfg, source=path)
