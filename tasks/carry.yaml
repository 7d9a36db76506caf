# The carry's stack: the paper's (tasks/avoid.yaml, A16-A30) for the cooperative
# transport, with the carry's repulsion and a joint acceleration limit
# (docs/transport.md, "The avoidance").
#   level 1: EE pose tracking (A17-A18)
#   level 2: repulsion (A19-A21), weight 1 - beta, and S1/E1/W1 posture
#            recovery (A22-A23), weight beta (A28-A29)
#   hard:    joint position limits on q + q' dt, joint velocity limits, joint
#            acceleration limits |q'_k - q'_{k-1}| <= a_max dt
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
        L_max: 0.50      # m: starts 20 cm earlier than the paper's 0.30, so that the
                         # arm is already moving when the forearm (closing at up to
                         # 0.7 m/s) is near; the forearm at rest lies ~0.52 m away
        v_max: 0.5       # m/s: the speed at L_min
        mode: auto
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
    # rad: the commands stay this far inside the URDF range, so the measured
    # joints stay inside it too.  A position servo under load does not stop on
    # its set-point: with the command held at a limit while the avoidance
    # pushes, the measured joint went past it by up to 4.7 mrad (w0; s1 1.5
    # mrad), over the approaches of scenarios/approaches/ (partners 1-4,
    # 0.6 m/s; issue 20).  10 mrad is twice that, 0.3-0.6 % of a joint's range.
    margin: 0.02
    # rad: the levels below the pose task (the avoidance's null-space motion,
    # the posture) may not take a joint into the last 0.15 rad of its range
    # further than the pose task does, so that an avoidance does not use up
    # the joint the carry needs next.  From behind the elbow the avoidance
    # drove w0 to its limit and the EE went 35 mm off its target; with 0.15 rad
    # kept, 8.4 mm (scenarios/approaches/behind.yaml at 0.6 m/s, partners 1-4;
    # docs/transport.md, "The approaches").  0.15 rad is 3-5 % of a joint's range.
    reserve: 0.15
  - type: joint_velocity
  - type: joint_acceleration
    # rad/s^2.  Baxter publishes no acceleration limits.  What its actuators
    # could do: (URDF effort limit - gravity) / joint inertia (pinocchio's CRBA
    # at the grasp posture) is 14-63 rad/s^2 for s0-e1, > 130 rad/s^2 for the
    # wrist.  What its position servos follow is less: without acceleration
    # feed-forward a joint trails by ~M q''/Kp (s0: ~6 mrad per rad/s^2,
    # Kp 200 N m/rad, wbc/world/servo.py).  Measured in the obstacle carry
    # (docs/transport.md): 6/12 rad/s^2 removed the squeeze jolt, 4/8 also
    # keeps the EE within 5 mm with perception; below (s0 at 2-2.5) the
    # avoidance is too slow to keep 10 cm.  For scale, Rethink's MoveIt
    # configuration (baxter_moveit_config/config/joint_limits.yaml) plans
    # trajectories with 0.5-1 rad/s^2.  The carry feeds the avoidance's
    # self-motion's share of that trail forward (CarryConfig.servo_lead,
    # wbc/control/servo_lead.py; docs/transport.md, "Session 11").  8/16
    # since session 12, which read the pose level's residual (170 mm/s from
    # behind at 0.5 m/s, at 4/8) as this bound's; it was the QP's first level
    # trading its task against the curvature on its free direction
    # (wbc/qp/hierarchy.py, "Free directions"; fixed in session 13).  Since
    # that fix, over the six approaches x 4 speeds (partners 1-4; cells
    # within 2.5 N / EE within 5 mm / closest at the repulsion's v_max, side
    # and two): 4/8 22 / 21 / 98 and 95 mm, 6/12 22 / 23 / 103 and 99 mm,
    # 8/16 21 / 23 / 106 and 101 mm: only 8/16 keeps L_min at v_max
    # (docs/transport.md, "Session 13").
    a_max: {right_s0: 8.0, right_s1: 8.0, right_e0: 8.0, right_e1: 8.0,
            right_w0: 16.0, right_w1: 16.0, right_w2: 16.0}
    braking: true      # stop before the position limits at a_max
solver:
  backend: proxsuite
  regularization: 1.0e-10
