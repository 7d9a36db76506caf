# PAL Robotics' Talos, a floating-base humanoid (the example-robot-data URDF,
# found through the installed package).  The root is a free-flyer
# (`root_joint`: 7 configuration values x y z qx qy qz qw, 6 velocities in the
# pelvis frame, no limits); every other joint of the URDF is controlled (32).
name: talos
urdf:
  package: example-robot-data
  path: robots/talos_data/robots/talos_reduced.urdf
  mesh_dirs: [".."]
floating_base: true
controlled_joints: all
# frames of interest: tasks name these or any URDF frame
frames:
  left_foot: left_sole_link
  right_foot: right_sole_link
  left_hand: gripper_left_base_link
  right_hand: gripper_right_base_link
  torso: torso_2_link
# the grippers and the head stay where they are in the reference posture
recovery_joints: [torso_1_joint, torso_2_joint]
# the "half_sitting" posture of example-robot-data's srdf/talos.srdf (rad; the
# base 1.01927 m above the floor, upright)
reference_posture:
  root_joint: [0.0, 0.0, 1.01927, 0.0, 0.0, 0.0, 1.0]
  arm_left_1_joint: 0.25847
  arm_left_2_joint: 0.173046
  arm_left_3_joint: -0.0002
  arm_left_4_joint: -0.525366
  arm_left_5_joint: 0.0
  arm_left_6_joint: 0.0
  arm_left_7_joint: 0.1
  arm_right_1_joint: -0.25847
  arm_right_2_joint: -0.173046
  arm_right_3_joint: 0.0002
  arm_right_4_joint: -0.525366
  arm_right_5_joint: 0.0
  arm_right_6_joint: 0.0
  arm_right_7_joint: 0.1
  gripper_left_joint: 0.0
  gripper_right_joint: 0.0
  head_1_joint: 0.0
  head_2_joint: 0.0
  leg_left_1_joint: 0.0
  leg_left_2_joint: 0.0
  leg_left_3_joint: -0.411354
  leg_left_4_joint: 0.859395
  leg_left_5_joint: -0.448041
  leg_left_6_joint: -0.001708
  leg_right_1_joint: 0.0
  leg_right_2_joint: 0.0
  leg_right_3_joint: -0.411354
  leg_right_4_joint: 0.859395
  leg_right_5_joint: -0.448041
  leg_right_6_joint: -0.001708
  torso_1_joint: 0.0
  torso_2_joint: 0.006761
