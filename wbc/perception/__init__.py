"""Perception: obstacles from the depth camera (NOTES.md section 4; docs/perception.md).

Depth frame + joint state -> world points -> voxels -> self filter -> EE
exclusion regions -> obstacle clusters -> closest robot-obstacle pairs for the
repulsion task (A19) and β (A29).  The controller loop uses
:class:`~wbc.perception.source.PerceptionSource` (the transport loop's obstacle
source) or :class:`~wbc.perception.tracker.ObstacleTracker` directly.
"""

from wbc.perception.config import PerceptionConfig, load_perception_config
from wbc.perception.pipeline import Perception, PerceptionResult, load_perception
from wbc.perception.source import PerceptionSource
from wbc.perception.tracker import FrameStatus, ObstacleState, ObstacleTracker

__all__ = ["FrameStatus", "ObstacleState", "ObstacleTracker", "Perception",
           "PerceptionConfig", "PerceptionResult", "PerceptionSource",
           "load_perception", "load_perception_config"]
