"""The perception config's schema lives in :mod:`wbc.config.perception` (the one
configuration home); this module re-exports it for the code that imports it here."""

from wbc.config.perception import (
    CapsuleSpec,
    CloudConfig,
    DistanceConfig,
    ExclusionConfig,
    MotionConfig,
    PerceptionConfig,
    RegionConfig,
    RoiConfig,
    SegmentConfig,
    SelfFilterConfig,
    ShapeConfig,
    TimingConfig,
    VoxelConfig,
    load_perception_config,
)

__all__ = ["CapsuleSpec", "CloudConfig", "DistanceConfig", "ExclusionConfig", "MotionConfig",
           "PerceptionConfig", "RegionConfig", "RoiConfig", "SegmentConfig", "SelfFilterConfig",
           "ShapeConfig", "TimingConfig", "VoxelConfig", "load_perception_config"]
