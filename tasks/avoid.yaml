# The paper's stack (A16-A30), recast as a strict-priority QP.
#   level 1: EE pose tracking (A17-A18)
#   level 2: repulsion of the closest robot points (A19-A21), weight 1 - beta,
#            and posture recovery of S1/E1/W1 (A22-A23), weight beta (A28-A29)
#   hard:    joint position limits on q + q' dt, joint velocity limits
robot: ../robots/baxter.yaml
dt: 0.01                 # s, Baxter's 100 Hz
levels:
  - name: ee
    tasks:
      - type: pose
        name: pose       # how the carry, the blend and Stack.task() find it
        gain: 5.0        # K_e (1/s)
  - name: avoid_and_recover
    tasks:
      - type: repulsion
        name: repulsion
        weight: 1 - beta
        L_min: 0.10      # m
        L_max: 0.30      # m
        v_max: 0.25      # m/s
        mode: auto       # 3-D (A19) when the point can move in 3-D, else scalar (A21)
        rank_threshold: 1.0e-3   # m/rad
      - type: posture
        name: posture
        weight: beta
        joints: [right_s1, right_e1, right_w1]
        gain: 1.0        # K_r (1/s)
# beta (A29) reads the repulsion task's L_min / L_max and the nearest pair
blend:
  tasks: [repulsion]
constraints:
  - type: joint_position
  - type: joint_velocity
solver:
  backend: proxsuite
  regularization: 1.0e-10
