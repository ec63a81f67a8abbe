"""The LocalScene: everything a tracker knows, built from one RangeScan by perception.

Thesis notation (section 5.1.2, fig. 5.1): an occlusion plane G is bounded by the obstacle
edge B_e in front, the two lateral occlusion edges O_e (rays from the sensor through the
ends of B_e), and the range edge O_r at max range. The ends of B_e are the occlusion
vertices O_v. Each plane carries a frame at the tracker:

* ``r_hat`` — in G, from the tracker towards B_e (towards the foot of the perpendicular from
  the sensor onto the line of B_e);
* ``p_hat`` — along B_e (from ``edge_start`` to ``edge_end``);
* ``n_hat`` — normal to G, **pointing to the visible side**: away from the region the
  obstacle hides. A target in view therefore has a non-negative signed distance
  ``e = (x_target - origin) . n_hat`` near the plane, and moving the tracker along
  ``+n_hat`` swings G about B_e away from the visible side's targets (fig. 5.4b).

The 2-D analogue (chapter 3) is :class:`PlanarScene`: the star-shaped visibility polygon of
the horizontal ring, its gap edges and obstacle vertices.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

# Plane kinds, by the angle between n_hat and the vertical.
PLANE_VERTICAL = 0
"""A near-vertical plane (n_hat near horizontal): a vertical building corner or wall end."""
PLANE_HORIZONTAL = 1
"""A near-horizontal plane (n_hat near vertical): a roof edge or wall top."""
PLANE_OBLIQUE = 2
"""Anything in between."""
PLANE_KIND_NAMES = {
    PLANE_VERTICAL: "vertical",
    PLANE_HORIZONTAL: "horizontal",
    PLANE_OBLIQUE: "oblique",
}

# Gap-edge kinds of the planar slice (section 3.1.1).
GAP_OCCLUSION = 0
GAP_RANGE = 1
GAP_FOV = 2
GAP_KIND_NAMES = {GAP_OCCLUSION: "occlusion", GAP_RANGE: "range", GAP_FOV: "fov"}


def _empty(*shape: int) -> NDArray[np.float64]:
    return np.zeros(shape, dtype=np.float64)


@dataclass(frozen=True, eq=False)
class OcclusionPlanes:
    """n occlusion planes, vectorised (structure of arrays).

    Attributes
    ----------
    origin : (3,) float64
        Sensor position the planes were seen from (m).
    edge_start, edge_end : (n, 3) float64
        Ends of the obstacle edge B_e (m); they are the occlusion vertices O_v.
    r_hat, n_hat, p_hat : (n, 3) float64
        Unit frame of each plane (see the module docstring for the orientation convention).
    far_start, far_end : (n, 3) float64
        Ends of the range edge O_r: the lateral edges O_e run from ``edge_start`` to
        ``far_start`` and from ``edge_end`` to ``far_end``, at ``max_range`` from ``origin``.
    kind : (n,) int8
        PLANE_VERTICAL, PLANE_HORIZONTAL or PLANE_OBLIQUE.
    support : (n,) int32
        Number of scan points that produced the edge (a confidence measure).
    validated : bool
        Set only by :meth:`trusted`, for planes valid by construction (perception's): their
        vector fields are read-only, so they stay as they were made, and the trackers'
        check (``valid_planes``) is skipped but for the origin. Not an argument: planes
        made any other way, those derived from trusted ones (``subset``,
        ``dataclasses.replace``) included, are checked.
    """

    origin: NDArray[np.float64]
    edge_start: NDArray[np.float64]
    edge_end: NDArray[np.float64]
    r_hat: NDArray[np.float64]
    n_hat: NDArray[np.float64]
    p_hat: NDArray[np.float64]
    far_start: NDArray[np.float64]
    far_end: NDArray[np.float64]
    kind: NDArray[np.int8]
    support: NDArray[np.int32]
    validated: bool = field(default=False, init=False, repr=False, compare=False)

    @classmethod
    def trusted(cls, **fields: Any) -> OcclusionPlanes:
        """Planes their maker guarantees valid (finite, with edges of at least the minimum
        edge length and unit frames, p_hat = n_hat x r_hat): the vector fields are made
        read-only and the planes marked ``validated``."""
        planes = cls(**fields)
        for name in _PLANE_VECTORS:
            np.asarray(getattr(planes, name)).flags.writeable = False
        object.__setattr__(planes, "validated", True)
        return planes

    def __getstate__(self) -> dict[str, Any]:
        # A copy or unpickled planes own new (writeable) arrays: they are checked again.
        return {**self.__dict__, "validated": False}

    def __len__(self) -> int:
        return int(self.edge_start.shape[0])

    @staticmethod
    def empty(origin: NDArray[np.float64] | None = None) -> OcclusionPlanes:
        """No planes."""
        o = np.zeros(3) if origin is None else np.asarray(origin, dtype=np.float64)
        z = _empty(0, 3)
        return OcclusionPlanes(o, z, z, z, z, z, z, z, np.zeros(0, np.int8), np.zeros(0, np.int32))

    @staticmethod
    def concatenate(*parts: OcclusionPlanes) -> OcclusionPlanes:
        """The planes of ``parts`` (seen from the same origin, that of the first) in order."""
        if not parts:
            raise ValueError("OcclusionPlanes.concatenate needs at least one set of planes")
        fields = (
            "edge_start",
            "edge_end",
            "r_hat",
            "n_hat",
            "p_hat",
            "far_start",
            "far_end",
            "kind",
            "support",
        )
        return OcclusionPlanes(
            parts[0].origin, *(np.concatenate([getattr(q, f) for q in parts]) for f in fields)
        )

    def subset(self, index: NDArray | slice | list[int]) -> OcclusionPlanes:
        """The planes selected by ``index`` (a mask, index array or slice)."""
        return OcclusionPlanes(
            self.origin,
            self.edge_start[index],
            self.edge_end[index],
            self.r_hat[index],
            self.n_hat[index],
            self.p_hat[index],
            self.far_start[index],
            self.far_end[index],
            self.kind[index],
            self.support[index],
        )


_PLANE_VECTORS = ("edge_start", "edge_end", "r_hat", "n_hat", "p_hat", "far_start", "far_end")
"""The (n, 3) fields of :class:`OcclusionPlanes` that a tracker's plane check reads."""


@dataclass(frozen=True, eq=False)
class RangeSurface:
    """The part of the sensing sphere with no return within max range (section 5.3.2).

    Attributes
    ----------
    mask : (h, w) bool
        True where the scan had no return (range ``inf``).
    directions : (m, 3) float64
        Unit directions of (a downsampled set of) those rays.
    coverage : float
        Fraction of the scan's rays with no return, in [0, 1].
    max_range : float
        D_max (m).
    fov : float
        Horizontal field of view (rad); ``2*pi`` = no FoV boundary.
    fov_bounds : (2,) float64
        World-frame azimuths (rad) of the right and left FoV boundaries; NaN if ``fov`` is
        ``2*pi``.
    """

    mask: NDArray[np.bool_]
    directions: NDArray[np.float64]
    coverage: float
    max_range: float
    fov: float = 2.0 * np.pi
    fov_bounds: NDArray[np.float64] = field(default_factory=lambda: np.full(2, np.nan))


@dataclass(frozen=True, eq=False)
class TargetEstimate:
    """What the tracker believes about the target (from the laser only).

    Attributes
    ----------
    detected : bool
        The target's geoms were hit by this scan.
    tracked : bool
        Detected now, or missed for no more than the hold period (section 3.8); False once
        the target is declared lost.
    position : (3,) float64
        Latest position estimate (m): the centroid of this scan's target hits when
        detected, else the last one; NaN if never seen.
    velocity : (3,) float64
        Velocity estimate (m/s) from the recent positions (section 3.1.2: quadratic fit of
        the last three); zeros when unknown.
    velocity_sigma : float
        Standard deviation of the velocity estimate (m/s): inf when unknown.
    steps_since_seen : int
        Control steps since the last detection (0 when detected now).
    last_seen_position : (3,) float64
        Position at the last detection (m); NaN if never seen.
    covariance : (6, 6) float64 or None
        Covariance of (position, velocity) (m^2, m^2/s, m^2/s^2) from the Kalman filter
        (``PerceptionConfig.target_filter = "kalman"``,
        :mod:`~aerial_vantage.perception.target_filter`), predicted like the mean through
        missed scans; None from the centroid estimator, whose only uncertainty is
        ``velocity_sigma``.
    """

    detected: bool
    tracked: bool
    position: NDArray[np.float64]
    velocity: NDArray[np.float64]
    velocity_sigma: float
    steps_since_seen: int
    last_seen_position: NDArray[np.float64]
    covariance: NDArray[np.float64] | None = None

    @property
    def position_covariance(self) -> NDArray[np.float64] | None:
        """The (3, 3) position block of ``covariance`` (m^2), or None."""
        return None if self.covariance is None else self.covariance[:3, :3]

    @property
    def velocity_covariance(self) -> NDArray[np.float64] | None:
        """The (3, 3) velocity block of ``covariance`` (m^2/s^2), or None."""
        return None if self.covariance is None else self.covariance[3:, 3:]

    @staticmethod
    def unknown() -> TargetEstimate:
        """Never seen."""
        nan = np.full(3, np.nan)
        return TargetEstimate(False, False, nan, np.zeros(3), float("inf"), 10**9, nan)


@dataclass(frozen=True, eq=False)
class MovingObstacles:
    """m obstacles the detector tracks (vectorised): the tracks of sec. 3.8's clusters that
    are not the target's (:func:`~.movers.moving_obstacles`), moving or at rest.

    Their returns are obstacle points as well; these say where each one is going, for the
    clearance of eq. 3.24 in its moving frame
    (:func:`~aerial_vantage.tracking.clearance.movers_feasible`).

    Attributes
    ----------
    position : (m, 3) float64
        Each obstacle's track position (m): the centroid of its returns, filtered.
    velocity : (m, 3) float64
        Its track velocity (m/s).
    points : (n, 3) float64
        Returns of this scan on the obstacles (m), at most :data:`MOVER_POINTS` each.
    owner : (n,) int64
        The obstacle (row of ``position``) each of ``points`` lies on.
    """

    position: NDArray[np.float64]
    velocity: NDArray[np.float64]
    points: NDArray[np.float64]
    owner: NDArray[np.int64]

    def __len__(self) -> int:
        return int(self.position.shape[0])

    def points_of(self, j: int) -> NDArray[np.float64]:
        """(k, 3) float64: the returns on obstacle ``j``."""
        return self.points[self.owner == j]

    @staticmethod
    def empty() -> MovingObstacles:
        """None (the oracle detector tracks no other object)."""
        return MovingObstacles(_empty(0, 3), _empty(0, 3), _empty(0, 3), np.zeros(0, np.int64))


MOVER_POINTS = 64
"""The most returns (:attr:`MovingObstacles.points`) kept per obstacle, evenly spaced in the
scan's order: enough to outline a body of a few metres at the tracker's clearance."""


@dataclass(frozen=True, eq=False)
class TrackerState:
    """The tracker's knowledge of itself (odometry), not ground truth about the target."""

    position: NDArray[np.float64]
    """(3,) float64, m."""
    velocity: NDArray[np.float64]
    """(3,) float64, m/s."""
    heading: float = 0.0
    """Yaw (rad)."""
    time: float = 0.0
    """Simulation time (s)."""


@dataclass(frozen=True, eq=False)
class GapEdges:
    """g gap edges of the planar visibility polygon (chapter 3), vectorised.

    Attributes
    ----------
    start : (g, 2) float64
        The end nearer the tracker. For an occlusion gap this is the obstacle vertex O_v.
    end : (g, 2) float64
        The far end (at max range for occlusion and FoV gaps).
    kind : (g,) int8
        GAP_OCCLUSION, GAP_RANGE or GAP_FOV.
    side : (g,) int8
        +1 if the hidden region lies counter-clockwise of the edge seen from the tracker,
        -1 if clockwise; 0 for range gaps.
    """

    start: NDArray[np.float64]
    end: NDArray[np.float64]
    kind: NDArray[np.int8]
    side: NDArray[np.int8]

    def __len__(self) -> int:
        return int(self.start.shape[0])

    @staticmethod
    def empty() -> GapEdges:
        """No gap edges."""
        return GapEdges(_empty(0, 2), _empty(0, 2), np.zeros(0, np.int8), np.zeros(0, np.int8))


@dataclass(frozen=True, eq=False)
class PlanarScene:
    """The planar slice (chapters 3 and 4): the horizontal ring turned into a 2-D scene.

    Attributes
    ----------
    origin : (2,) float64
        Tracker position (m).
    heading : float
        Sensor heading (rad).
    angles : (k,) float64
        World-frame angle (rad) of each polygon vertex ray, increasing.
    ranges : (k,) float64
        Range (m) along each ray, clipped to max range where there is no return.
    polygon : (k, 2) float64
        Star-shaped visibility polygon V, counter-clockwise (for a FoV below 360° it
        includes ``origin`` as a vertex).
    is_obstacle : (k,) bool
        True where the vertex lies on an obstacle (a real return).
    gaps : GapEdges
        Escape gap edges.
    obstacle_vertices : (q, 2) float64
        The O_v of the occlusion gaps (same as ``gaps.start`` for those gaps).
    obstacle_points : (m, 2) float64
        Obstacle returns for clearance constraints.
    max_range, fov : float
        Sensor limits (m, rad).
    """

    origin: NDArray[np.float64]
    heading: float
    angles: NDArray[np.float64]
    ranges: NDArray[np.float64]
    polygon: NDArray[np.float64]
    is_obstacle: NDArray[np.bool_]
    gaps: GapEdges
    obstacle_vertices: NDArray[np.float64]
    obstacle_points: NDArray[np.float64]
    max_range: float
    fov: float = 2.0 * np.pi


@dataclass(frozen=True, eq=False)
class LocalScene:
    """Everything a tracker may use in one control step.

    Attributes
    ----------
    tracker : TrackerState
        The tracker's own state.
    planes : OcclusionPlanes
        Occlusion planes (without the target: a segmented target is transparent).
    range_surface : RangeSurface
        No-return directions and FoV limits.
    obstacle_points : (m, 3) float64
        Downsampled obstacle hits (m) for clearance constraints.
    target : TargetEstimate
        The target estimate.
    planar : PlanarScene | None
        The horizontal slice, when perception was asked for it.
    max_range : float
        D_max (m).
    target_radius : float
        The radius (m) perception takes the target to have (its model's hull sphere,
        ``PerceptionConfig.target_radius``; 0 for a point target): a prior of the
        estimator, not an observation.
    movers : MovingObstacles
        The objects the detector tracks, other than the target, with their velocities (none
        under the oracle detector).

    A scene made by :meth:`deferred` computes ``planes``, ``range_surface`` and
    ``obstacle_points`` when one of them is first read, and keeps them: a planar tracker,
    which reads none of them, does not pay for them, and whoever reads them (a recording)
    gets the same values as from an eager scene.
    """

    tracker: TrackerState
    planes: OcclusionPlanes
    range_surface: RangeSurface
    obstacle_points: NDArray[np.float64]
    target: TargetEstimate
    planar: PlanarScene | None = None
    max_range: float = 60.0
    target_radius: float = 0.0
    movers: MovingObstacles = field(default_factory=MovingObstacles.empty)

    @classmethod
    def deferred(
        cls,
        tracker: TrackerState,
        target: TargetEstimate,
        volumetric: Callable[[], tuple[OcclusionPlanes, RangeSurface, NDArray[np.float64]]],
        planar: PlanarScene | None = None,
        max_range: float = 60.0,
        target_radius: float = 0.0,
        movers: MovingObstacles | None = None,
    ) -> LocalScene:
        """A scene whose ``planes``, ``range_surface`` and ``obstacle_points`` are
        ``volumetric()``, called once, when one of them is first read."""
        scene = object.__new__(cls)
        for name, value in (
            ("tracker", tracker),
            ("target", target),
            ("planar", planar),
            ("max_range", max_range),
            ("target_radius", target_radius),
            ("movers", MovingObstacles.empty() if movers is None else movers),
            ("_volumetric", volumetric),
        ):
            object.__setattr__(scene, name, value)
        return scene

    @property
    def volumetric_ready(self) -> bool:
        """Whether ``planes``, ``range_surface`` and ``obstacle_points`` are computed."""
        return "planes" in self.__dict__

    def __getattr__(self, name: str) -> Any:
        # Only reached for an attribute not set: the volumetric parts of a deferred scene
        # not read yet.
        state = self.__dict__
        if name in _VOLUMETRIC and "_volumetric" in state:
            values = state["_volumetric"]()
            for key, value in zip(_VOLUMETRIC, values, strict=True):
                object.__setattr__(self, key, value)
            del state["_volumetric"]
            return state[name]
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    def __getstate__(self) -> dict[str, Any]:
        # A copy or a pickle holds the computed parts, not the function computing them.
        self.planes  # noqa: B018 - computes a deferred scene's volumetric parts
        return dict(self.__dict__)


_VOLUMETRIC = ("planes", "range_surface", "obstacle_points")
"""The parts of a :class:`LocalScene` that :meth:`LocalScene.deferred` computes on demand."""
