# The five experiments over 64 partners (seeds 1-64) in the built-in default
# world (scenarios/default.yaml): the population figures of issue 17
# (docs/transport.md, "Over 64 partners"; docs/sweep.md).
#   wbc sweep sweeps/partners64.yaml --out out/partners64
name: partners64
description: the five experiments x partners 1-64, default scenario
experiments: [position-only, force-control, interference, generalize, obstacle]
partners: 1-64
