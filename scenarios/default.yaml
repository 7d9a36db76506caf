# The default world: the "Carry" stage of NOTES.md section 5 (Fig. C4b / A1).
# Baxter's right arm holds a 1 kg box against a person's hands with its EE pad;
# on the cue at 1 s both carry it 5 cm forward, 25 cm left and 15 cm up in ~6 s; a
# person's forearm comes at the robot's elbow from the side, is closest from
# 4 s to 5 s, and leaves by 6.5 s.  All values SI (m, s, kg, N, rad).
name: default
description: carry with force control past an obstacle that approaches the elbow at 4 s
duration: 10.0
seed: 0
robot:
  description: ../robots/baxter.yaml
  # the grasp posture: pad (EE z axis) horizontal, pointing forward (+x), at
  # (0.78, -0.40, 0.00) m, the elbow out to the right; chosen for joint-limit
  # margin (> 0.5 rad on every joint along the whole carry)
  q0: {right_s0: -0.4604, right_s1: 0.2730, right_e0: 0.6451, right_e1: 1.8352,
       right_w0: 2.0572, right_w1: 1.1557, right_w2: 0.8251}
box:
  mass: 1.0
  size: [0.20, 0.30, 0.20]     # along the squeeze axis, across, up
  friction: 0.6                # slip threshold m g / (2 mu) = 8.2 N
  crush_force: 60.0
  placement: at_pad
  support: true
partner:
  seed: 1
  grasp_time: 0.0
carry:
  start_time: 1.0              # the "lift" cue
  duration: 6.0                # at the nominal pace
  displacement: [0.05, 0.25, 0.15]
obstacles:
  # a person's forearm (radius 4.5 cm, 35 cm long, axis along x) comes from the
  # robot's right; at 4-5 s it is ~5-8 cm from the elbow of the unavoiding arm
  - name: forearm
    shape: capsule
    size: [0.045, 0.13]
    path:
      - {t: 0.0, pos: [0.42, -1.30, 0.40], rpy: [0.0, 1.5708, 0.0]}
      - {t: 2.5, pos: [0.42, -1.30, 0.40], rpy: [0.0, 1.5708, 0.0]}
      - {t: 4.0, pos: [0.42, -0.76, 0.38], rpy: [0.0, 1.5708, 0.0]}
      - {t: 5.0, pos: [0.42, -0.76, 0.38], rpy: [0.0, 1.5708, 0.0]}
      - {t: 6.5, pos: [0.42, -1.30, 0.40], rpy: [0.0, 1.5708, 0.0]}
camera:
  enabled: true
  width: 320
  height: 240
  fovy_deg: 45.0
  rate: 30.0
  range: [0.5, 4.0]
  pos: [2.2, -1.6, 0.55]
  look_at: [0.55, -0.45, 0.2]
ft_sensor:
  rate: 50.0
  averaging: 0.01       # s: each sample the mean of its last 10 ms (docs/world.md section 7)
  force_noise: 0.1
  torque_noise: 0.005
physics:
  timestep: 0.002
