# Written by tools/approach_scenarios.py (issue 20; its docstring says how):
# the default carry with a forearm coming up under the elbow from below.
# Peak speed 0.6 m/s: it leaves its start (0.6 m out) at path[1].t = 2.125 s
# (t_go = 4.0 - 1.875 x 0.6 / v). All values SI.
name: approach_below
description: the default carry; a forearm comes up under the elbow from below, peaking
  at 0.6 m/s, closest (3 cm from an unavoiding arm) at 4.0 s for 1.0 s
duration: 10.0
seed: 0
robot:
  description: ../../robots/baxter.yaml
  q0: {right_s0: -0.4604, right_s1: 0.273, right_e0: 0.6451, right_e1: 1.8352, right_w0: 2.0572,
    right_w1: 1.1557, right_w2: 0.8251}
box:
  mass: 1.0
  size: [0.2, 0.3, 0.2]
  friction: 0.6
  crush_force: 60.0
  placement: at_pad
  support: true
partner: {seed: 1, grasp_time: 0.0}
carry:
  start_time: 1.0
  duration: 6.0
  displacement: [0.05, 0.25, 0.15]
obstacles:
- name: forearm
  shape: capsule
  size: [0.045, 0.13]
  path:
  - t: 0.0
    pos: [0.2799, -0.5891, -0.5646]
    rpy: [0.0, 1.5708, 0.0]
  - t: 2.125
    pos: [0.2799, -0.5891, -0.5646]
    rpy: [0.0, 1.5708, 0.0]
  - t: 4.0
    pos: [0.2799, -0.5891, 0.0354]
    rpy: [0.0, 1.5708, 0.0]
  - t: 5.0
    pos: [0.2799, -0.5891, 0.0354]
    rpy: [0.0, 1.5708, 0.0]
  - t: 6.5
    pos: [0.2799, -0.5891, -0.5646]
    rpy: [0.0, 1.5708, 0.0]
camera:
  enabled: true
  width: 320
  height: 240
  fovy_deg: 45.0
  rate: 30.0
  range: [0.5, 4.0]
  pos: [2.2, -1.6, 0.55]
  look_at: [0.55, -0.45, 0.2]
ft_sensor: {rate: 50.0, averaging: 0.01, force_noise: 0.1, torque_noise: 0.005}
physics: {timestep: 0.002}
