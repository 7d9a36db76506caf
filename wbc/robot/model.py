"""Robot kinematics on pinocchio: EE pose, frame Jacobians, point Jacobians.

The controller's own model of the arm.  It is built from a robot description
(:class:`wbc.config.robot.RobotConfig`): the URDF is loaded by pinocchio and
reduced to the controlled joints, the others locked at ``locked_pose``.  All
quantities are SI (m, rad, s) and, unless said otherwise, in the world frame
(the URDF root).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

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
    """Joint limits of the controlled joints: positions (rad), velocities (rad/s)."""

    q_min: np.ndarray
    q_max: np.ndarray
    v_max: np.ndarray


class RobotModel:
    """Kinematics of the controlled joints of one robot.

    Call :meth:`update` with the joint positions once per tick; the accessors
    then read pinocchio's cached data (forward kinematics, joint Jacobians,
    frame placements), so each costs a single pinocchio call.
    """

    def __init__(self, config: RobotConfig, source: str | Path | None = None) -> None:
        self.config = config
        self.source = str(source) if source is not None else None
        urdf, mesh_dirs = self._urdf_path(config)
        self.urdf_path = urdf
        self.mesh_dirs = mesh_dirs
        full = pin.buildModelFromUrdf(str(urdf))
        self.full_model = full
        names = list(full.names)[1:]
        for i, j in enumerate(config.controlled_joints):
            if j not in names:
                self._err(f"joint not in the URDF {urdf.name}", f"controlled_joints[{i}]", j)
            if full.joints[full.getJointId(j)].nq != 1:
                self._err("only 1-DOF (revolute/prismatic) joints can be controlled",
                          f"controlled_joints[{i}]", j)
        for k in config.locked_pose:
            if k not in names:
                self._err(f"joint not in the URDF {urdf.name}", f"locked_pose.{k}", k)
            if k in config.controlled_joints:
                self._err("a controlled joint cannot be locked", f"locked_pose.{k}", k)
        q_full = pin.neutral(full)
        for k, v in config.locked_pose.items():
            jid = full.getJointId(k)
            q_full[full.joints[jid].idx_q] = v
        lock = [full.getJointId(n) for n in names if n not in config.controlled_joints]
        self.model: pin.Model = pin.buildReducedModel(full, lock, q_full)
        self.data: pin.Data = self.model.createData()
        self.q_full_locked = q_full
        self.nv: int = self.model.nv
        self.joint_names: list[str] = list(self.model.names)[1:]
        # reduced-model order may differ from the YAML order: keep pinocchio's
        self.joint_index = {n: self.model.joints[self.model.getJointId(n)].idx_v
                            for n in self.joint_names}
        if not self.model.existFrame(config.ee_frame):
            self._err("frame not in the URDF", "ee_frame", config.ee_frame)
        self.ee_frame_id: int = self.model.getFrameId(config.ee_frame)

        self.recovery_indices = np.array(
            [self._joint_idx(j, f"recovery_joints[{i}]")
             for i, j in enumerate(config.recovery_joints)], dtype=int)
        self.q_ref = 0.5 * (self.model.lowerPositionLimit + self.model.upperPositionLimit)
        for k, v in config.reference_posture.items():
            self.q_ref[self._joint_idx(k, f"reference_posture.{k}")] = v
        v_max = self.model.velocityLimit.copy()
        for k, v in config.velocity_limits.items():
            v_max[self._joint_idx(k, f"velocity_limits.{k}")] = v
        if np.any(~np.isfinite(v_max)) or np.any(v_max <= 0):
            self._err("the URDF gives no finite velocity limit; set velocity_limits",
                      "velocity_limits", dict(zip(self.joint_names, v_max.tolist(), strict=True)))
        self.limits = JointLimits(self.model.lowerPositionLimit.copy(),
                                  self.model.upperPositionLimit.copy(), v_max)
        for k, v in config.reference_posture.items():
            i = self.joint_index[k]
            if not self.limits.q_min[i] <= v <= self.limits.q_max[i]:
                self._err(f"outside the joint limits [{self.limits.q_min[i]:.4g}, "
                          f"{self.limits.q_max[i]:.4g}] rad", f"reference_posture.{k}", v)

        links = {}
        for link, caps in config.collision.items():
            if not self.model.existFrame(link):
                self._err("link not in the URDF", f"collision.{link}", link)
            links[link] = caps
        self.capsules = CapsuleModel.from_config(self, links)
        self._q = None

    # ------------------------------------------------------------------ loading
    def _err(self, msg: str, field: str, value: object) -> None:
        raise ConfigError(msg, file=self.source, field=field, value=value)

    def _joint_idx(self, name: str, field: str) -> int:
        if name not in self.joint_index:
            self._err("not a controlled joint of this robot", field, name)
        return self.joint_index[name]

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
        """The reference posture ``q_ref`` (rad)."""
        return self.q_ref.copy()

    def update(self, q: np.ndarray) -> None:
        """Forward kinematics, joint Jacobians and frame placements at ``q`` (rad)."""
        pin.computeJointJacobians(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)
        self._q = q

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

    def frame_id(self, name: str) -> int:
        if not self.model.existFrame(name):
            raise ConfigError("frame not in the robot model", field="frame", value=name)
        return self.model.getFrameId(name)


def load_robot(path: str | Path) -> RobotModel:
    """Load a robot description YAML and build its :class:`RobotModel`."""
    path = Path(path)
    cfg = load_model(RobotConfig, path)
    cfg.base_dir = path.resolve().parent
    return RobotModel(cfg, source=path)
