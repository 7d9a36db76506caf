# The problem pink and placo solve (the `tick` benchmark's case 1): EE pose with
# a light posture task on all joints in one soft level, joint limits hard.
robot: ../robots/baxter.yaml
dt: 0.01
levels:
  - name: ik
    tasks:
      - type: pose
        gain: 5.0
      - type: posture
        weight: 1.0e-3
        joints: [right_s0, right_s1, right_e0, right_e1, right_w0, right_w1, right_w2]
        gain: 1.0
constraints:
  - type: joint_position
  - type: joint_velocity
solver:
  backend: proxsuite
