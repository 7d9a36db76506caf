# Both stages of NOTES.md section 5 (Appendix B-C): "Move" from the robot's
# reference posture to the box, then "Carry" with the partner.  The box waits
# on its stand; the partner puts their hands on it at 4 s (from 3 cm away),
# squeezes, and on the cue at 5 s both carry it.  No obstacle.  SI units.
name: move_and_carry
description: move to the box on its stand, grasp it with the partner, carry it
duration: 12.0
seed: 0
robot:
  description: ../robots/baxter.yaml
  q0: {}                       # the robot YAML's reference posture
box:
  mass: 1.0
  size: [0.20, 0.30, 0.20]
  friction: 0.6
  crush_force: 60.0
  # where the default scenario's grasp posture puts its pad: the box's -x face
  # at (0.79, -0.40, 0.0), i.e. the pad face at right_gripper + 1 cm along z
  placement: {pos: [0.89, -0.40, 0.0], yaw: 0.0}
  support: true
partner:
  seed: 1
  grasp_time: 4.0
  standoff: 0.03
carry:
  start_time: 5.0
  duration: 6.0
  displacement: [0.05, 0.25, 0.15]
obstacles: []
camera:
  enabled: true
ft_sensor:
  rate: 50.0
  averaging: 0.01       # s: each sample the mean of its last 10 ms (docs/world.md section 7)
