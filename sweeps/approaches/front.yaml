# Written by tools/approach_scenarios.py: speeds [0.3, 0.5, 0.7, 1.0] m/s through the
# forearm's start time t_go = 4.0 - 1.875 x 0.6 / v (s).
#   wbc sweep sweeps/approaches/front.yaml --out out/approach_front
name: approach_front_speeds
description: the obstacle carry, forearm at the elbow from in front, held upright,
  15 deg above the horizontal (clear of the box), at (0.3, 0.5, 0.7, 1.0) m/s peak
scenario: ../../scenarios/approaches/front.yaml
experiments: [obstacle]
partners: 1-16
variants:
  obstacles[0].path[1].t: [0.25, 1.75, 2.393, 2.875]
combine: zip
