# Baxter, both arms: 14 controlled joints from one description (the URDF and
# meshes of the PyPI package example-robot-data).  No EE frame: tasks name the
# hands (`left_hand`, `right_hand`) or any URDF frame.  The capsules of the
# right arm are those of robots/baxter.yaml, the left arm's those fitted for
# tasks/perception.yaml's self filter (python -m wbc.perception.body), both by
# the same fit of the link meshes.
name: baxter_both_arms
urdf:
  package: example-robot-data
  path: robots/baxter_description/urdf/baxter.urdf
  mesh_dirs: [".."]
controlled_joints: [left_s0, left_s1, left_e0, left_e1, left_w0, left_w1, left_w2,
                    right_s0, right_s1, right_e0, right_e1, right_w0, right_w1, right_w2]
frames:
  left_hand: left_gripper
  right_hand: right_gripper
# every other joint (the head) is locked at 0
# (A22-A23) on each arm
recovery_joints: [left_s1, left_e1, left_w1, right_s1, right_e1, right_w1]
# the right arm's reference of robots/baxter.yaml, mirrored for the left
# (through the sagittal plane: s0, e0, w0, w2 change sign)
reference_posture:
  left_s0: -0.35
  left_s1: -0.55
  left_e0: 0.0
  left_e1: 1.3
  left_w0: 0.0
  left_w1: 0.8
  left_w2: 0.0
  right_s0: 0.35
  right_s1: -0.55
  right_e0: 0.0
  right_e1: 1.3
  right_w0: 0.0
  right_w1: 0.8
  right_w2: 0.0
velocity_limits: {}
collision:
  left_upper_shoulder:
    - {a: [0.0233, -0.0000, 0.1640], b: [0.0233, -0.0000, 0.3369], radius: 0.1637}
  left_lower_shoulder:
    - {a: [-0.0028, -0.0000, -0.0000], b: [0.0395, -0.0000, -0.0000], radius: 0.1181}
  left_upper_elbow:
    - {a: [0.0202, 0.0001, 0.0815], b: [0.0202, 0.0001, 0.2588], radius: 0.1156}
  left_lower_elbow:
    - {a: [-0.0001, -0.0000, -0.0000], b: [0.0057, -0.0000, -0.0000], radius: 0.1107}
  left_upper_forearm:
    - {a: [-0.0066, -0.0000, 0.0096], b: [-0.0066, -0.0000, 0.2552], radius: 0.0794}
  left_lower_forearm:
    - {a: [0.0009, 0.0016, -0.0015], b: [0.0905, 0.0016, -0.0015], radius: 0.0977}
  left_wrist:
    - {a: [-0.0000, 0.0000, 0.0584], b: [-0.0000, 0.0000, 0.1197], radius: 0.0566}
  left_gripper_base_link:
    - {a: [0.0048, 0.0000, 0.0009], b: [0.0044, 0.0000, 0.0011], radius: 0.0577}
    - {a: [-0.0056, 0.0000, 0.1178], b: [0.0056, 0.0000, 0.1178], radius: 0.0255}
  right_upper_shoulder:
    - {a: [0.0233, -0.0000, 0.1640], b: [0.0233, -0.0000, 0.3369], radius: 0.1637}
  right_lower_shoulder:
    - {a: [-0.0028, -0.0000, -0.0000], b: [0.0395, -0.0000, -0.0000], radius: 0.1181}
  right_upper_elbow:
    - {a: [0.0202, 0.0001, 0.0815], b: [0.0202, 0.0001, 0.2588], radius: 0.1156}
  right_lower_elbow:
    - {a: [-0.0001, -0.0000, -0.0000], b: [0.0057, -0.0000, -0.0000], radius: 0.1107}
  right_upper_forearm:
    - {a: [-0.0066, -0.0000, 0.0096], b: [-0.0066, -0.0000, 0.2552], radius: 0.0794}
  right_lower_forearm:
    - {a: [0.0009, 0.0016, -0.0015], b: [0.0905, 0.0016, -0.0015], radius: 0.0977}
  right_wrist:
    - {a: [-0.0000, 0.0000, 0.0584], b: [-0.0000, 0.0000, 0.1197], radius: 0.0566}
  right_gripper_base_link:
    - {a: [-0.0001, -0.0000, -0.0042], b: [0.0025, -0.0000, 0.0005], radius: 0.0546}
    - {a: [-0.0002, 0.0132, 0.1178], b: [0.0002, -0.0132, 0.1178], radius: 0.0192}
