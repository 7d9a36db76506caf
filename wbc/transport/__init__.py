"""Cooperative transport end to end: the control loop, teaching, the experiments.

NOTES §2 and §5: the core stack, the learned stage primitives and the
admittance force controller, run against a robot through
:class:`wbc.interface.RobotInterface` (the simulated world or a real Baxter).
"""

from wbc.transport.loop import CarryController, ControlLog, ObstacleSource

__all__ = ["CarryController", "ControlLog", "ObstacleSource"]
