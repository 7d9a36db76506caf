# Franka Emika Panda (the URDF and meshes of the PyPI package
# example-robot-data, found through the installed package); the fingers are
# locked.  For examples/panda_reach_position.py.
name: panda
urdf:
  package: example-robot-data
  path: robots/panda_description/urdf/panda.urdf
  mesh_dirs: [".."]
controlled_joints: [panda_joint1, panda_joint2, panda_joint3, panda_joint4, panda_joint5,
                    panda_joint6, panda_joint7]
ee_frame: panda_hand
frames:
  hand: panda_hand
# the "ready" posture (rad)
reference_posture:
  panda_joint1: 0.0
  panda_joint2: -0.785
  panda_joint3: 0.0
  panda_joint4: -2.356
  panda_joint5: 0.0
  panda_joint6: 1.571
  panda_joint7: 0.785
