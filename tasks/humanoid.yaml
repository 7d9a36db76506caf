# Whole-body control of the floating-base Talos (robots/talos.yaml: a free-flyer
# root, 32 joints): both feet fixed, the centre of mass over the support
# polygon, a hand reaching, the posture below.  Targets default to where the
# frames (and the CoM) are at the first tick; set them by name:
# stack.task("hand").set_target(...).
#   level 1: both feet fixed (6-D poses of the soles)
#   level 2: the centre of mass in x and y (its height left free)
#   level 3: the right hand's position (its orientation left free)
#   level 4: the half-sitting posture of every joint, lightly
robot: ../robots/talos.yaml
dt: 0.01
levels:
  - name: contacts
    tasks:
      - {type: pose, name: left_foot, frame: left_foot, gain: 10.0}
      - {type: pose, name: right_foot, frame: right_foot, gain: 10.0}
  - name: balance
    tasks:
      - {type: com, name: com, mask: [true, true, false], gain: 5.0}
  - name: reach
    tasks:
      - {type: position, name: hand, frame: right_hand, gain: 5.0}
  - name: posture
    tasks:
      - {type: posture, name: posture, joints: all, gain: 1.0}
constraints:
  - type: joint_position
  - type: joint_velocity
