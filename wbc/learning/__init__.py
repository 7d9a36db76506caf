"""Learning from demonstrations: GMR fusion, motion and force DMPs on one phase.

The paper's (A1)-(A13) and Appendix B, as corrected in NOTES.md section 1.  The
modules, one concept each:

* :mod:`~wbc.learning.canonical` - the phase ``s`` (A3), ``tau`` in seconds
* :mod:`~wbc.learning.basis` - the Gaussian basis of the forcing term (A4-A5)
* :mod:`~wbc.learning.integration` - the exact discretisation of (A9-A10)
* :mod:`~wbc.learning.dmp` - the multi-dimensional DMP with moving goal (A6-A10):
  fit, vectorised rollout, generalisation
* :mod:`~wbc.learning.stepper` - several DMPs on one phase, one tick at a time
* :mod:`~wbc.learning.rotation` - the smallest rotation between two directions
* :mod:`~wbc.learning.force` - the force DMP (A11-A13)
* :mod:`~wbc.learning.orientation` - orientation on SO(3) (log map about the start)
* :mod:`~wbc.learning.gmr_fusion` - GMR over several demonstrations (Appendix B)
* :mod:`~wbc.learning.learn` - from demonstrations to a stage's fitted DMPs
* :mod:`~wbc.learning.stage` - the Move / Carry stage primitive the controller steps
* :mod:`~wbc.learning.stage_data` - its task, per-tick sample and rollout records
* :mod:`~wbc.learning.demos` - the demonstration file format, validated loading
* :mod:`~wbc.learning.model_io` - versioned model files

The configuration (:class:`LearnConfig`, :class:`FusionConfig`) lives in
:mod:`wbc.config.learning` and is re-exported here.

Typical use::

    from wbc.learning import load_demos, learn_carry, load_stage

    stage = learn_carry(load_demos("demos/carry"))       # GMR + 4 DMPs
    stage.save("out/carry.json")
    stage = load_stage("out/carry.json")
    stage.reset(goal=[0.7, -0.1, 0.3], force_start=25.0, force_goal=25.0)
    sample = stage.step(0.01)     # every control tick: sample.position, .force, ...
"""

from wbc.config.learning import FusionConfig, LearnConfig
from wbc.learning.canonical import ALPHA_PHASE, CanonicalSystem
from wbc.learning.demos import (
    DemoLimits,
    Demonstration,
    as_demonstrations,
    load_demo,
    load_demos,
    save_demo,
)
from wbc.learning.dmp import DMP, DMPTrajectory
from wbc.learning.force import ForceDMP
from wbc.learning.gmr_fusion import Fusion, fuse
from wbc.learning.model_io import load_dmp, save_dmp
from wbc.learning.orientation import OrientationChart
from wbc.learning.stage import StagePrimitive, learn_carry, learn_move, load_stage, save_stage
from wbc.learning.stage_data import StageSample, StageTask, StageTrajectory
from wbc.learning.stepper import DMPSample, PhaseStepper

__all__ = [
    "ALPHA_PHASE", "CanonicalSystem", "DMP", "DMPSample", "DMPTrajectory", "DemoLimits",
    "Demonstration", "ForceDMP", "Fusion", "FusionConfig", "LearnConfig", "OrientationChart",
    "PhaseStepper", "StagePrimitive", "StageSample", "StageTask", "StageTrajectory",
    "as_demonstrations", "fuse", "learn_carry", "learn_move", "load_demo", "load_demos",
    "load_dmp", "load_stage", "save_demo", "save_dmp", "save_stage",
]
