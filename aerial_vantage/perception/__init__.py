"""Perception: RangeScan -> LocalScene (range discontinuities -> occlusion planes, range
surface, obstacle points, target estimate, planar slice). Never imports MuJoCo.

The front door is :class:`Perception` (:mod:`~aerial_vantage.perception.pipeline` lists its
stages in order); :func:`describe_scene` summarises its output.
"""

from aerial_vantage.perception.config import PerceptionConfig
from aerial_vantage.perception.describe import describe_scene
from aerial_vantage.perception.discontinuities import Discontinuities, find_discontinuities
from aerial_vantage.perception.pipeline import Perception, check_scan
from aerial_vantage.perception.planar import planar_scene
from aerial_vantage.perception.planes import occlusion_planes
from aerial_vantage.perception.rays import Rays, classify
from aerial_vantage.perception.scene import (
    GapEdges,
    LocalScene,
    OcclusionPlanes,
    PlanarScene,
    RangeSurface,
    TargetEstimate,
    TrackerState,
)
from aerial_vantage.perception.surface import obstacle_points, range_surface, voxel_downsample
from aerial_vantage.perception.target import TargetTracker, quadratic_velocity
from aerial_vantage.perception.target_filter import KalmanTargetFilter
from aerial_vantage.perception.target_imm import ImmTargetFilter

__all__ = [
    "Discontinuities",
    "GapEdges",
    "ImmTargetFilter",
    "KalmanTargetFilter",
    "LocalScene",
    "OcclusionPlanes",
    "Perception",
    "PerceptionConfig",
    "PlanarScene",
    "RangeSurface",
    "Rays",
    "TargetEstimate",
    "TargetTracker",
    "TrackerState",
    "check_scan",
    "classify",
    "describe_scene",
    "find_discontinuities",
    "obstacle_points",
    "occlusion_planes",
    "planar_scene",
    "quadratic_velocity",
    "range_surface",
    "voxel_downsample",
]
