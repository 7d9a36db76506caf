# Baxter's two arms holding a box between the hands (robots/baxter_both_arms.yaml,
# 14 joints), one elbow free to avoid an obstacle.
#   level 1: the arms keep apart: self-collision repulsion between the forearms,
#            wrists and grippers of the two arms (capsule to capsule)
#   level 2: the grip: the left hand's pose in the right hand's frame (the box
#            between them; its target is the relative pose at the first tick),
#            and the right hand's pose in the world (where the box goes)
#   level 3: repulsion from obstacles (A19-A21), weight 1 - beta, the
#            posture recovery of both arms (A22-A23), weight beta, and a light
#            damping of every joint
#   hard:    joint position and velocity limits
robot: ../robots/baxter_both_arms.yaml
dt: 0.01
levels:
  - name: arms_apart
    tasks:
      - type: self_collision
        name: arms_apart
        groups:
          - [left_lower_forearm, left_wrist, left_gripper_base_link]
          - [right_lower_forearm, right_wrist, right_gripper_base_link]
        L_min: 0.05      # m
        L_max: 0.15      # m
        v_max: 0.2       # m/s
  - name: box
    tasks:
      - type: relative_pose
        name: grip
        frame: left_hand
        root: right_hand
        gain: 5.0        # 1/s
      - type: pose
        name: box
        frame: right_hand
        gain: 5.0
  - name: avoid_and_recover
    tasks:
      - type: repulsion
        name: repulsion
        weight: 1 - beta
        L_min: 0.10
        L_max: 0.30
        v_max: 0.25
      - type: posture
        name: posture    # the robot's recovery joints: s1, e1, w1 of both arms
        weight: beta
        gain: 1.0
      # the grip and the box leave 2 directions: six posture rows in them can ask
      # for large joint speeds where those directions barely move the joints;
      # a light damping bounds them
      - type: damping
        name: damping
        weight: 0.01
blend:
  tasks: [repulsion]
constraints:
  - type: joint_position
  - type: joint_velocity
