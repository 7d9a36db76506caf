"""The simulated world (MuJoCo): Baxter, box, partner, F/T sensor, obstacles, depth camera.

NOTES.md section 5: the method is proved on a world the controller does not
own.  Build one from a scenario file and hand the controller ``world.robot``
(a :class:`wbc.interface.RobotInterface`), never the world itself; evaluate
with ``world.truth`` (ground truth: events, squeeze, distances).  See
``docs/world.md``.
"""

from wbc.config.scenario import Scenario, load_scenario, scenario_from_dict
from wbc.world.sim_robot import SimRobot
from wbc.world.truth import GroundTruth
from wbc.world.world import World

__all__ = ["GroundTruth", "Scenario", "SimRobot", "World", "load_scenario",
           "scenario_from_dict"]
