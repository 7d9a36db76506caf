"""The scenario schema lives in :mod:`wbc.config.scenario` (the one configuration
home); this module re-exports it for the code that imports it here.  (The
scenario's ``carry`` section is :class:`CarryPlan`, what the partner knows of
the carry; the carry loop's settings are :class:`wbc.config.carry.CarryConfig`.)"""

from wbc.config.scenario import (
    REPO_ROOT,
    BoxConfig,
    BoxPose,
    CameraConfig,
    CarryPlan,
    ContactConfig,
    DepthNoise,
    FTSensorConfig,
    Interference,
    ObstacleConfig,
    PadConfig,
    PartnerConfig,
    PhysicsConfig,
    RobotSection,
    Scenario,
    ServoConfig,
    Waypoint,
    default_scenario_path,
    load_scenario,
    scenario_from_dict,
)

__all__ = ["REPO_ROOT", "BoxConfig", "BoxPose", "CameraConfig", "CarryPlan", "ContactConfig",
           "DepthNoise", "FTSensorConfig", "Interference", "ObstacleConfig", "PadConfig",
           "PartnerConfig", "PhysicsConfig", "RobotSection", "Scenario", "ServoConfig",
           "Waypoint", "default_scenario_path", "load_scenario", "scenario_from_dict"]
