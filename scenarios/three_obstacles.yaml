# The default carry (scenarios/default.yaml) with the three obstacle shapes:
# a sphere comes down on the upper arm (closest at 2-3 s), the forearm of
# default.yaml at the elbow (4-5 s), a box up under the forearm (6-7 s).
# Closest approach to an arm that does not avoid: ball 8 cm (shoulder),
# forearm 3 cm (elbow), crate 6 cm (lower forearm).  All values SI.
name: three_obstacles
description: the default carry past a sphere, a forearm and a box, one after the other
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
  - name: ball
    shape: sphere
    size: [0.08]
    path:
      - {t: 0.0, pos: [0.18, -0.56, 1.20]}
      - {t: 1.2, pos: [0.18, -0.56, 1.20]}
      - {t: 2.2, pos: [0.18, -0.56, 0.60]}
      - {t: 3.0, pos: [0.18, -0.56, 0.60]}
      - {t: 4.0, pos: [0.18, -0.56, 1.20]}
  - name: forearm
    shape: capsule
    size: [0.045, 0.13]
    path:
      - {t: 0.0, pos: [0.42, -1.30, 0.40], rpy: [0.0, 1.5708, 0.0]}
      - {t: 2.5, pos: [0.42, -1.30, 0.40], rpy: [0.0, 1.5708, 0.0]}
      - {t: 4.0, pos: [0.42, -0.76, 0.38], rpy: [0.0, 1.5708, 0.0]}
      - {t: 5.0, pos: [0.42, -0.76, 0.38], rpy: [0.0, 1.5708, 0.0]}
      - {t: 6.5, pos: [0.42, -1.30, 0.40], rpy: [0.0, 1.5708, 0.0]}
  - name: crate
    shape: box
    size: [0.06, 0.06, 0.06]
    path:
      - {t: 0.0, pos: [0.45, -0.25, -0.70]}
      - {t: 5.0, pos: [0.45, -0.25, -0.70]}
      - {t: 6.2, pos: [0.45, -0.22, -0.07]}
      - {t: 7.0, pos: [0.45, -0.22, -0.07]}
      - {t: 8.2, pos: [0.45, -0.25, -0.70]}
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
