"""Cooperative transport end to end: the control loop, teaching, the experiments.

NOTES §2 and §5: the core stack, the learned stage primitives and the
admittance force controller, run against a robot through
:class:`wbc.interface.RobotInterface` (the simulated world or a real Baxter).
The loop is a pipeline of named stages (:mod:`wbc.transport.stages`) on one
:class:`Tick` a control period, watched by :class:`LoopObserver` objects.
"""

from wbc.interface import ObstacleSource
from wbc.transport.loop import CarryController, LoopObserver, Observer
from wbc.transport.pipeline import Pipeline, Stage
from wbc.transport.tick import ControlLog, Tick

__all__ = ["CarryController", "ControlLog", "LoopObserver", "ObstacleSource", "Observer",
           "Pipeline", "Stage", "Tick"]
