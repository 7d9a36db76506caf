"""URDF -> MJCF: the world's kinematics are the controller's (NOTES.md section 5)."""

from __future__ import annotations

import mujoco
import numpy as np

from wbc.world.meshes import TriMesh, cached_obj, simplify


def test_ee_and_every_link_agree_with_pinocchio(make_world):
    world = make_world()
    rm, m = world.robot_model, world.model
    d = mujoco.MjData(m)
    rng = np.random.default_rng(7)
    qadr = world.servo.qadr
    ee = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, rm.config.ee_frame)
    bodies = {link: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, link)
              for link in world.parts.links}
    worst_p = worst_R = 0.0
    for _ in range(40):
        q = rng.uniform(rm.limits.q_min, rm.limits.q_max)
        d.qpos[qadr] = q
        mujoco.mj_kinematics(m, d)
        rm.update(q)
        M = rm.ee_pose()
        assert np.linalg.norm(d.xpos[ee] - M.translation) < 1e-6
        for link, b in bodies.items():
            F = rm.data.oMf[rm.model.getFrameId(link)]
            worst_p = max(worst_p, float(np.linalg.norm(d.xpos[b] - F.translation)))
            worst_R = max(worst_R, float(np.abs(d.xmat[b].reshape(3, 3) - F.rotation).max()))
    assert worst_p < 1e-6
    assert worst_R < 1e-6


def test_fixed_links_are_kept_as_bodies(make_world):
    world = make_world()
    m = world.model
    for link in ("right_gripper", "right_hand_link", "right_gripper_base_link",
                 "right_arm_mount", "right_upper_forearm_visual", "left_gripper"):
        assert mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, link) >= 0, link
    # every URDF link is a body of the same name
    assert len(world.parts.links) == len(set(world.parts.links))
    for link in world.parts.links:
        assert mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, link) >= 0
    # only the controlled joints move the robot
    robot_joints = [m.joint(j).name for j in range(m.njnt)
                    if m.joint(j).name.startswith("right_") or m.joint(j).name.startswith("left_")]
    assert tuple(robot_joints) == world.robot.joint_names == tuple(world.robot_model.joint_names)


def test_collision_capsules_are_the_robot_yaml_ones(make_world):
    world = make_world()
    m, caps = world.model, world.robot_model.capsules
    assert len(world.parts.capsule_geoms) == len(caps)
    for (gname, link), r, cap_link in zip(world.parts.capsule_geoms, caps.radius, caps.links,
                                          strict=True):
        g = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, gname)
        assert link == cap_link
        assert abs(m.geom_size[g][0] - r) < 1e-12
        assert m.geom_group[g] == 3                        # not seen by the camera
        assert m.geom_contype[g] != 0


def test_urdf_joint_limits_damping_and_torque_limits(make_world):
    world = make_world()
    m, rm = world.model, world.robot_model
    for i, j in enumerate(world.servo.joints):
        jid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j)
        assert np.allclose(m.jnt_range[jid], [rm.limits.q_min[i], rm.limits.q_max[i]])
        assert m.dof_damping[m.jnt_dofadr[jid]] == 0.7
        effort = 50.0 if j[-2] in "se" else 15.0
        assert np.allclose(m.jnt_actfrcrange[jid], [-effort, effort])


def test_simplify_keeps_the_shape_within_the_cell():
    rng = np.random.default_rng(0)
    # a finely tessellated unit sphere of radius 0.1 m
    u, v = np.meshgrid(np.linspace(0, np.pi, 60), np.linspace(0, 2 * np.pi, 120))
    P = 0.1 * np.c_[(np.sin(u) * np.cos(v)).ravel(), (np.sin(u) * np.sin(v)).ravel(),
                    np.cos(u).ravel()]
    from scipy.spatial import ConvexHull

    hull = ConvexHull(P + rng.normal(0, 1e-9, P.shape))
    mesh = TriMesh(P, hull.simplices)
    out = simplify(mesh, 0.01)
    assert len(out.faces) < len(mesh.faces) / 3
    r = np.linalg.norm(out.vertices, axis=1)
    assert np.all(np.abs(r - 0.1) < 0.01 * np.sqrt(3) / 2 + 1e-9)
    assert out.faces.max() < len(out.vertices)


def test_visual_meshes_are_converted_once_and_cached(tmp_path, make_world):
    from wbc.robot.resources import package_root

    src = package_root("example-robot-data") / "robots/baxter_description/meshes/wrist/W2.DAE"
    a = cached_obj(src, max_faces=200, cache=tmp_path)
    mtime = a.stat().st_mtime_ns
    b = cached_obj(src, max_faces=200, cache=tmp_path)
    assert a == b and b.stat().st_mtime_ns == mtime
    assert a.parent == tmp_path / "meshes"
    faces = sum(1 for line in a.read_text().splitlines() if line.startswith("f "))
    assert 0 < faces <= 200
    assert cached_obj(src, max_faces=400, cache=tmp_path) != a     # the budget is in the key
