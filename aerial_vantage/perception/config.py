"""Perception tolerances: every threshold of RangeScan -> LocalScene in one place.

The thresholds follow thesis section 3.8 (a range discontinuity is a change of range between
adjacent readings above a threshold; a target missed for a few steps is held before it is
declared lost) and section 5.5.2 (occlusion planes from thresholded range discontinuities of
a 3-D scan). Symbols: r_n, r_f near / far range of a discontinuity, D_max the maximum range.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

TARGET_FILTERS = ("centroid", "kalman", "imm")
"""Allowed values of :attr:`PerceptionConfig.target_filter`."""


@dataclass(frozen=True)
class PerceptionConfig:
    """Tolerances of the perception pipeline (all lengths in m, angles in deg)."""

    jump_abs_tol: float = 0.5
    """Smallest range jump (m) between neighbouring rays that counts as a discontinuity."""
    jump_rel_tol: float = 0.1
    """Range jump threshold relative to the near range r_n: a jump needs
    ``r_f - r_n > max(jump_abs_tol, jump_rel_tol * r_n)`` (no return counts as D_max)."""
    target_bridge_max: int = 30
    """Longest run of target rays (rays) the neighbour comparison passes over: the target is
    transparent, so an obstacle edge right behind it is still found."""
    refine_limit: float = 0.25
    """The edge point is moved to the half-pixel ray between the near and far rays along the
    extrapolated near surface, by at most this fraction of r_n."""
    line_tol_abs: float = 0.15
    """Smallest distance (m) of an edge point from the plane G through the sensor and its
    straight edge that still counts as on the edge (the angular error of G)."""
    line_tol_px: float = 1.5
    """The same distance in pixels (the angular grid step times the point's range); the
    larger of this and ``line_tol_abs`` applies. Within G ``line_tol_along_rel`` applies."""
    line_tol_along_rel: float = 0.3
    """Distance of an edge point from its straight edge within G, relative to range (at
    least ``jump_abs_tol``): mostly depth along the line of sight, which is uncertain by
    metres where the edge's face is seen at a grazing angle (a pixel spans
    r * pixel / sin(incidence) of it), while G, through the sensor, does not depend on it."""
    max_split_rounds: int = 10
    """Rounds of recursive splitting of chains into straight edges (each round splits every
    bent chain once)."""
    min_support: int = 4
    """Fewest scan points an obstacle edge needs."""
    min_edge_length: float = 0.5
    """Shortest obstacle edge B_e kept (m)."""
    kind_tolerance_deg: float = 30.0
    """A plane is horizontal when n_hat is within this angle of vertical and vertical when
    n_hat is within this angle of horizontal; oblique otherwise (deg)."""
    duplicate_angle_deg: float = 20.0
    """A plane whose edge lies in a better supported plane's G and on its edge, with normals
    within this angle (deg), is the same edge seen by both the azimuth and the elevation
    test: it is dropped and the better plane extended over it."""
    voxel_size: float = 1.0
    """Voxel edge (m) for downsampling obstacle points."""
    obstacle_stride: int = 3
    """Ray stride (rows and columns) applied before voxel downsampling."""
    max_obstacle_points: int = 4000
    """Cap on the number of obstacle points (a regular subsample above it)."""
    direction_stride: int = 4
    """Ray stride (rows and columns) of the no-return directions kept in the range surface."""
    target_hold_steps: int = 3
    """Missed detections tolerated before the target is declared lost (section 3.8)."""
    target_position_sigma: float = 0.1
    """Standard deviation (m, per axis) of the target's centroid position, used for the
    velocity uncertainty."""
    ground_height: float | None = 0.0
    """Height (m) of the ground plane in the world frame (z = 0 by the worlds' convention:
    what a helicopter's altimeter measures from), or None if unknown. Two neighbouring rays
    that both end on the ground see one continuous surface, however far apart their ranges
    (grazing rays past a roof edge land metres apart on it): no discontinuity."""
    ground_tol: float = 0.05
    """Distance (m) from the ground plane within which a hit counts as on the ground."""
    target_filter: str = "centroid"
    """The target estimator (one of :data:`TARGET_FILTERS`): ``"centroid"`` (the default),
    the thesis' estimate: the hits' centroid and the quadratic-fit velocity of sec. 3.1.2
    (:class:`~aerial_vantage.perception.target.TargetTracker`); ``"kalman"``, this project's
    constant-velocity Kalman filter on the bias-corrected centroid, with a larger process
    noise on manoeuvres (:class:`~aerial_vantage.perception.target_filter.KalmanTargetFilter`);
    or ``"imm"``, this project's interacting multiple model filter of a quiet and a
    manoeuvring constant-velocity model on the same measurement
    (:class:`~aerial_vantage.perception.target_imm.ImmTargetFilter`). The keys below up to
    ``target_imm_maneuver_time`` are the filters' only."""
    target_accel_sigma: float = 0.5
    """Process noise of the Kalman filter: standard deviation (m/s^2, per axis) of the
    target's piecewise-constant white acceleration between manoeuvres. Calibrated with
    ``scripts/measure_estimator.py`` (standard suite, corner_hug, canyon, random_walk,
    evasive, 2 episodes of 200 steps each): with ``target_maneuver_accel_sigma`` = 4 the
    median velocity error over its claimed sigma is 0.78 (0.54 with the former single 2.0;
    0.89 is calibrated), the median error 0.24 m/s (0.34), the 95th percentile 1.79
    (1.72)."""
    target_maneuver_accel_sigma: float = 4.0
    """Process noise (m/s^2) of a manoeuvre, or 0 for none: an update whose normalised
    innovation squared under ``target_accel_sigma`` exceeds ``target_maneuver_nis`` is
    predicted again with this larger acceleration (Bar-Shalom et al. 2001, sec. 11.2, the
    adjustable level of process noise): a quiet sigma calibrated for straight flight, and
    the corners still followed."""
    target_maneuver_nis: float = 6.25
    """The threshold of the normalised innovation squared above which an update counts as a
    manoeuvre: 6.25 is the 90th percentile of a chi-square with 3 degrees of freedom."""
    target_imm_quiet_time: float = 5.0
    """The IMM's mean sojourn (s) in its quiet model (``target_accel_sigma``): over a scan
    of dt it switches to the manoeuvre with probability ``1 - exp(-dt / tau)``."""
    target_imm_maneuver_time: float = 1.0
    """The IMM's mean sojourn (s) in its manoeuvring model (``target_maneuver_accel_sigma``,
    which must be positive for ``target_filter = "imm"``)."""
    target_predict_horizon: float = 1.0
    """Longest prediction (s) past the last detection through missed scans; beyond it the
    estimate stays at the prediction at this horizon."""
    target_radius: float = 0.5
    """The target's radius (m): the hull sphere of ``models/helicopter`` (the episode sets it
    from the model). The hits lie on its near side."""
    target_depth_fraction: float = 2.0 / 3.0
    """The centroid of the hits is moved ``target_depth_fraction * target_radius`` away from
    the sensor along the line of sight: 2/3 for a sphere (the hits' mean depth in front of
    its centre)."""
    target_depth_sigma: float = 0.11
    """Standard deviation (m) of the depth correction ``target_depth_fraction *
    target_radius`` itself, a term of the filter's measurement noise along the line of sight:
    the target is not the ideal sphere of the correction (a partly occluded or grazed target
    leaves a cap of another depth). Measured against ground truth with
    ``scripts/measure_estimator.py``: the corrected centroid's error along the line of sight
    has an interquartile spread of 0.15 m (normal-equivalent sigma), the rest of R accounts
    for 0.10 m, hence sqrt(0.15^2 - 0.10^2) ~ 0.11; with it the mean squared error over R
    along the line of sight is 1.3 (2.8 without), across 1.2."""
    range_noise_sigma: float = 0.0
    """The laser's range noise (m, standard deviation; the episode sets it from
    ``[sensor] noise_sigma``), a term of the filter's measurement noise."""
    target_initial_speed_sigma: float = 3.0
    """Standard deviation (m/s, per axis) of the velocity when a track starts (at v' = 0)."""

    def __post_init__(self) -> None:
        positive = {
            "jump_abs_tol": self.jump_abs_tol,
            "line_tol_abs": self.line_tol_abs,
            "line_tol_px": self.line_tol_px,
            "voxel_size": self.voxel_size,
            "target_position_sigma": self.target_position_sigma,
            "ground_tol": self.ground_tol,
            "target_accel_sigma": self.target_accel_sigma,
            "target_radius": self.target_radius,
            "target_initial_speed_sigma": self.target_initial_speed_sigma,
            "target_imm_quiet_time": self.target_imm_quiet_time,
            "target_imm_maneuver_time": self.target_imm_maneuver_time,
        }
        if self.target_filter not in TARGET_FILTERS:
            raise ValueError(
                f"PerceptionConfig.target_filter must be one of {', '.join(TARGET_FILTERS)}, "
                f"got {self.target_filter!r}"
            )
        for name, value in positive.items():
            if not value > 0:
                raise ValueError(f"PerceptionConfig.{name} must be > 0, got {value!r}")
        if self.target_filter == "imm" and not self.target_maneuver_accel_sigma > 0:
            raise ValueError(
                "PerceptionConfig.target_maneuver_accel_sigma must be > 0 for "
                f"target_filter = 'imm' (its manoeuvring model), got "
                f"{self.target_maneuver_accel_sigma!r}"
            )
        non_negative = {
            "jump_rel_tol": self.jump_rel_tol,
            "line_tol_along_rel": self.line_tol_along_rel,
            "refine_limit": self.refine_limit,
            "min_edge_length": self.min_edge_length,
            "target_hold_steps": self.target_hold_steps,
            "target_bridge_max": self.target_bridge_max,
            "target_predict_horizon": self.target_predict_horizon,
            "target_maneuver_accel_sigma": self.target_maneuver_accel_sigma,
            "target_maneuver_nis": self.target_maneuver_nis,
            "target_depth_fraction": self.target_depth_fraction,
            "target_depth_sigma": self.target_depth_sigma,
            "range_noise_sigma": self.range_noise_sigma,
        }
        for name, value in non_negative.items():
            if not value >= 0:
                raise ValueError(f"PerceptionConfig.{name} must be >= 0, got {value!r}")
        for name in (
            "target_accel_sigma",
            "target_maneuver_accel_sigma",
            "target_maneuver_nis",
            "target_predict_horizon",
            "target_radius",
            "target_depth_fraction",
            "target_depth_sigma",
            "range_noise_sigma",
            "target_initial_speed_sigma",
        ):
            value = getattr(self, name)
            if isinstance(value, bool) or not math.isfinite(value):
                raise ValueError(f"PerceptionConfig.{name} must be finite, got {value!r}")
        at_least_one = {
            "min_support": self.min_support,
            "max_split_rounds": self.max_split_rounds,
            "obstacle_stride": self.obstacle_stride,
            "max_obstacle_points": self.max_obstacle_points,
            "direction_stride": self.direction_stride,
        }
        if self.ground_height is not None and not math.isfinite(self.ground_height):
            raise ValueError(
                f"PerceptionConfig.ground_height must be finite or None, got {self.ground_height!r}"
            )
        for name, value in at_least_one.items():
            if not (isinstance(value, int) and value >= 1):
                raise ValueError(f"PerceptionConfig.{name} must be an integer >= 1, got {value!r}")
        if not 0 < self.kind_tolerance_deg <= 45:
            raise ValueError(
                "PerceptionConfig.kind_tolerance_deg must be in (0, 45], "
                f"got {self.kind_tolerance_deg!r}"
            )
        if not 0 < self.duplicate_angle_deg < 90:
            raise ValueError(
                "PerceptionConfig.duplicate_angle_deg must be in (0, 90), "
                f"got {self.duplicate_angle_deg!r}"
            )


DEFAULT_CONFIG = PerceptionConfig()
"""The default tolerances (a frozen instance, shared as the default argument)."""
