"""The perception front door: RangeScan -> LocalScene (thesis 3.8, 5.1.2, 5.5.2).

One call per control step, one pass in the order of the data flow, each stage handing its
typed result to the next and never going back to the scan:

1. validate the scan (:func:`check_scan`) and classify its rays once
   (:mod:`~aerial_vantage.perception.rays`: hit, no return, unknown) -> :class:`Rays`;
2. its range discontinuities (:mod:`~aerial_vantage.perception.discontinuities`, over the
   neighbours of :mod:`~aerial_vantage.perception.neighbours`) -> ``Discontinuities``;
3. chains of near rays (:mod:`~aerial_vantage.perception.chains`), split into straight
   obstacle edges B_e (:mod:`~aerial_vantage.perception.edges`), each the edge of an
   occlusion plane G (:mod:`~aerial_vantage.perception.planes`) -> ``OcclusionPlanes``;
4. from the same :class:`Rays`: the range surface and the obstacle points
   (:mod:`~aerial_vantage.perception.surface`) and, on request, the planar slice
   (:mod:`~aerial_vantage.perception.planar`);
5. the target estimate, the only state: :mod:`~aerial_vantage.perception.target` (the
   thesis' centroid, by default), :mod:`~aerial_vantage.perception.target_filter` (the
   Kalman filter) or :mod:`~aerial_vantage.perception.target_imm` (the IMM filter), by
   ``PerceptionConfig.target_filter``.

Perception never imports MuJoCo and never sees ground truth.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from aerial_vantage.numerics import TOL
from aerial_vantage.perception.config import DEFAULT_CONFIG, PerceptionConfig
from aerial_vantage.perception.discontinuities import find_discontinuities
from aerial_vantage.perception.planar import planar_scene
from aerial_vantage.perception.planes import occlusion_planes
from aerial_vantage.perception.rays import Rays, classify
from aerial_vantage.perception.scene import (
    LocalScene,
    MovingObstacles,
    OcclusionPlanes,
    RangeSurface,
    TrackerState,
)
from aerial_vantage.perception.surface import obstacle_points, range_surface
from aerial_vantage.perception.target import TargetTracker
from aerial_vantage.perception.target_filter import KalmanTargetFilter
from aerial_vantage.perception.target_imm import ImmTargetFilter
from aerial_vantage.sensing.scan import RangeScan

_DEFAULT_PIXEL = np.deg2rad(1.0)


def check_scan(scan: RangeScan) -> RangeScan:
    """``scan.validate()`` plus the grid checks perception relies on; ``ValueError`` naming
    the field otherwise."""
    if not isinstance(scan, RangeScan):
        raise ValueError(f"perception needs a RangeScan, got {type(scan).__name__}")
    if scan.validated:  # a laser's scan, valid by construction and read-only
        return scan
    try:
        scan.validate()
    except (TypeError, IndexError) as err:
        raise ValueError(f"RangeScan is malformed: {err}") from err
    r = np.asarray(scan.ranges)
    if not np.issubdtype(r.dtype, np.floating):
        raise ValueError(f"RangeScan.ranges must be floating point, got dtype {r.dtype}")
    if np.asarray(scan.target_mask).dtype != np.bool_:
        raise ValueError(
            f"RangeScan.target_mask must be bool, got dtype {np.asarray(scan.target_mask).dtype}"
        )
    # -inf is already refused by validate() (ranges must be non-negative)
    for name in ("azimuths", "elevations", "times"):
        if not np.isfinite(getattr(scan, name)).all():
            raise ValueError(f"RangeScan.{name} must be finite")
    el, az = np.asarray(scan.elevations), np.asarray(scan.azimuths)
    if np.count_nonzero(el[1:] <= el[:-1]):
        raise ValueError("RangeScan.elevations must increase (rows low to high)")
    if np.count_nonzero(az[1:] <= az[:-1]):
        raise ValueError("RangeScan.azimuths must increase (columns counter-clockwise)")
    if not np.isfinite(scan.max_range):
        raise ValueError(f"RangeScan.max_range must be finite, got {scan.max_range}")
    if not (0.0 < scan.fov <= 2.0 * np.pi + TOL.full_circle):
        raise ValueError(f"RangeScan.fov must be in (0, 2*pi], got {scan.fov}")
    if not np.isfinite(scan.heading):
        raise ValueError(f"RangeScan.heading must be finite, got {scan.heading}")
    return scan


def pixel_angle(scan: RangeScan) -> float:
    """The scan's angular grid step (rad): the larger of the mean row and column steps."""
    steps = [
        float(a[-1] - a[0]) / (len(a) - 1) for a in (scan.elevations, scan.azimuths) if len(a) > 1
    ]
    return max(steps) if steps else _DEFAULT_PIXEL


class Perception:
    """RangeScan -> LocalScene, with the target estimate as the only state.

    Parameters
    ----------
    config : PerceptionConfig
        All tolerances.
    """

    def __init__(self, config: PerceptionConfig = DEFAULT_CONFIG) -> None:
        self.config = config
        self.target: TargetTracker | KalmanTargetFilter
        if config.target_filter == "imm":
            self.target = ImmTargetFilter(config)
        elif config.target_filter == "kalman":
            self.target = KalmanTargetFilter(config)
        else:
            self.target = TargetTracker(config)

    def reset(self) -> None:
        """Forget the target (a new episode)."""
        self.target.reset()

    def __call__(
        self,
        scan: RangeScan,
        tracker: TrackerState,
        *,
        planar: bool = False,
        movers: MovingObstacles | None = None,
    ) -> LocalScene:
        """Perceive one scan.

        Parameters
        ----------
        scan : RangeScan
            This control step's sweep.
        tracker : TrackerState
            The tracker's odometry; ``tracker.time`` stamps the target estimate.
        planar : bool
            Also build the planar slice (for the 2-D trackers). The occlusion planes, range
            surface and obstacle points are then computed when first read
            (:meth:`LocalScene.deferred`): a planar tracker reads none of them.
        movers : MovingObstacles, optional
            The other objects the target detector tracks this scan
            (:func:`~.movers.moving_obstacles`), handed on in the scene; none by default.

        Returns
        -------
        LocalScene
            Planes pass through the sensor position at the end of the sweep
            (``scan.origin``; the tracker position for an empty scan).

        Raises
        ------
        ValueError
            For a malformed scan or tracker state.
        """
        check_scan(scan)
        position = np.asarray(tracker.position, dtype=np.float64)
        if position.shape != (3,) or not np.isfinite(position).all():
            raise ValueError(
                f"TrackerState.position must be a finite (3,) vector, got {tracker.position!r}"
            )
        h, w = scan.shape
        origin = np.asarray(scan.origin, dtype=np.float64) if w else position
        rays = classify(scan)
        target = self.target.update(scan, tracker.time)
        if planar:
            return LocalScene.deferred(
                tracker,
                target,
                lambda: self.volumetric(rays, origin),
                planar=planar_scene(rays, self.config),
                max_range=float(scan.max_range),
                target_radius=self.config.target_radius,
                movers=movers,
            )
        planes, surface, points = self.volumetric(rays, origin)
        return LocalScene(
            tracker=tracker,
            planes=planes,
            range_surface=surface,
            obstacle_points=points,
            target=target,
            max_range=float(scan.max_range),
            target_radius=self.config.target_radius,
            movers=MovingObstacles.empty() if movers is None else movers,
        )

    def volumetric(
        self, rays: Rays, origin: NDArray[np.float64]
    ) -> tuple[OcclusionPlanes, RangeSurface, NDArray[np.float64]]:
        """The occlusion planes through ``origin`` (3,), the range surface and the obstacle
        points of the classified scan ``rays`` (stages 2-4 of the module)."""
        scan, config = rays.scan, self.config
        if rays.ranges.size:
            planes = occlusion_planes(
                find_discontinuities(rays, config),
                origin,
                float(scan.max_range),
                pixel_angle(scan),
                config,
            )
        else:
            planes = OcclusionPlanes.empty(origin)
        return planes, range_surface(rays, config), obstacle_points(rays, config)
