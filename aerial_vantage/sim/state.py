"""The simulation's state and the queries on it: named accessors, the sweep, ground truth.

:class:`SimulationState` declares what a
:class:`~aerial_vantage.sim.simulation.Simulation` holds (set up by its constructor and
:meth:`~aerial_vantage.sim.simulation.Simulation.reset`) and reads it without changing it:
the named accessors (``body_position("tracker")``), a whole laser sweep from the current pose,
and the ground truth for metrics and recording -- the line of sight (``segment_clear``), why
the target is not visible, separations, the stealth metric's exposure depth (chapter 4) and
the contacts. No tracker sees any of it.
"""

from __future__ import annotations

import functools
import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from aerial_vantage.config import LaserConfig, WorldConfig
from aerial_vantage.sensing.casters import RayCaster
from aerial_vantage.sensing.laser import Laser
from aerial_vantage.sensing.prism_caster import PrismCaster, PrismCity, segment_blocked
from aerial_vantage.sensing.scan import RangeScan
from aerial_vantage.sim.dynamics import VelocityController
from aerial_vantage.sim.exposure import LocalOccluders, Occluders, exposure_depth
from aerial_vantage.sim.movers import MoverMotion
from aerial_vantage.sim.raycast import geomgroup, segment_clear
from aerial_vantage.sim.target import EvasiveMotion, RandomWalkMotion, WaypointMotion
from aerial_vantage.world.builder import GROUP_GROUND, GROUP_STATIC, TARGET, TRACKER
from aerial_vantage.world.geometry import footprint_polygons, world_boxes

SEGMENT_PRISM_MIN = 5_000
"""From this many static boxes, :meth:`Simulation.segment_clear` (the ground-truth line of
sight) tests a segment against the prism backend's boxes near it: about 30 us whatever the
city, where ``mj_ray``, which tests every geom, takes 24 us at 3,025 buildings, 151 at
31,684 and 450 at 99,856."""


LOCAL_OCCLUDERS_MIN = 1000
"""Planar footprints from which the exposure metric indexes the city and works only near the
target (below it, one :class:`~aerial_vantage.sim.exposure.Occluders` of them all is
cheap)."""

STATIC_GROUPS = geomgroup(GROUP_GROUND, GROUP_STATIC)
"""Geom groups of the static city (ground, buildings, walls)."""


def _yaw_of(quat: NDArray[np.float64]) -> float:
    w, x, y, z = quat
    return math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


class SimulationState:
    """What a simulation holds, and the queries that read it (named accessors, the sweep,
    ground truth); set up by :class:`~aerial_vantage.sim.simulation.Simulation`."""

    world: WorldConfig
    model: Any
    """The MuJoCo model (``mujoco.MjModel``), this simulation's own copy."""
    data: Any
    """The MuJoCo state (``mujoco.MjData``)."""
    dt: float
    n_substeps: int
    dynamics: str
    laser_config: LaserConfig
    laser: Laser
    caster: RayCaster
    movers: MoverMotion | None
    motion: WaypointMotion | RandomWalkMotion | EvasiveMotion
    controllers: dict[str, VelocityController]
    _bid: dict[str, int]
    _site: dict[str, int]
    _dof: dict[str, int]
    _qpos: dict[str, int]
    _mass: dict[str, float]
    _q_des: NDArray[np.float64]
    _attitude_error: NDArray[np.float64]
    _yaw_des: dict[str, float]
    _group_at: list[int]
    _tracker_geoms: set[int]
    _target_radius: float
    _mover_bodies: NDArray[np.int64]
    _mover_geoms: set[int]
    tracker_command: NDArray[np.float64]
    target_command: NDArray[np.float64]
    collisions: int
    _in_contact: bool
    mover_collisions: int
    _mover_contact: bool

    # ------------------------------------------------------------------ named accessors

    @property
    def time(self) -> float:
        """Simulation time (s)."""
        return float(self.data.time)

    def body_position(self, agent: str) -> NDArray[np.float64]:
        """(3,) world position of ``"tracker"`` or ``"target"`` (m)."""
        return self.data.xpos[self._bid[agent]].copy()

    def body_velocity(self, agent: str) -> NDArray[np.float64]:
        """(3,) world linear velocity (m/s)."""
        d = self._dof[agent]
        return self.data.qvel[d : d + 3].copy()

    def heading(self, agent: str) -> float:
        """Yaw of the body (rad)."""
        return _yaw_of(self.data.xquat[self._bid[agent]])

    def mover_positions(self) -> NDArray[np.float64]:
        """(k, 3) positions of the movers' centres (m), in order (``mover0, mover1, ...``)."""
        return self.data.xpos[self._mover_bodies].copy()

    @property
    def mover_geoms(self) -> frozenset[int]:
        """Ground truth: the geom ids of the moving obstacles (what a scan's ``geom_ids``
        show where a ray hit a mover)."""
        return frozenset(self._mover_geoms)

    def sensor_position(self) -> NDArray[np.float64]:
        """(3,) position of the tracker's laser site (m)."""
        return self.data.site_xpos[self._site[TRACKER]].copy()

    # ------------------------------------------------------------------ sensing

    def sweep(self) -> RangeScan:
        """A whole laser sweep from the tracker's current pose (no time passes)."""
        return self.laser.sweep(self.sensor_position(), self.heading(TRACKER), self.time)

    # ------------------------------------------------------------------ ground truth

    def segment_clear(self, a: NDArray[np.float64], b: NDArray[np.float64]) -> bool:
        """Ground truth: the segment a -> b meets no building, wall, mover or the ground (a
        mover occludes as a building does, :meth:`MoverMotion.segment_blocked`). In a city
        of at least :data:`SEGMENT_PRISM_MIN` boxes cast by the prism backend, a segment
        above the ground is tested against the boxes near it
        (:func:`~aerial_vantage.sensing.prism_caster.segment_blocked`), not by ``mj_ray``."""
        if self.movers is not None and self.movers.segment_blocked(self.mover_positions(), a, b):
            return False
        prism = self._segment_city
        if prism is not None and min(float(a[2]), float(b[2])) > prism[1]:
            return not segment_blocked(prism[0], a, b)
        return segment_clear(self.model, self.data, a, b, STATIC_GROUPS)

    @functools.cached_property
    def _segment_city(self) -> tuple[PrismCity, float] | None:
        """The prism backend's city and the ground's height for :meth:`segment_clear`, or
        None (``mj_ray`` for every segment)."""
        caster = self.caster
        ground = getattr(caster, "ground", None)
        boxes = len(self.world.buildings) + len(self.world.walls)
        if not isinstance(caster, PrismCaster) or ground is None or boxes < SEGMENT_PRISM_MIN:
            return None
        return caster.city, float(ground.z)

    LOSS_REASONS = ("range", "fov", "blocked")
    """Why the target is not visible (:meth:`target_loss_reason`), in the order tested."""

    def target_loss_reason(self) -> str:
        """Ground truth: why the target is not visible from the laser, or ``""`` if it is.

        Tested in this order, the first that fails is the reason: ``"range"`` (the target's
        centre beyond ``max_range``), ``"fov"`` (outside the scanned elevation band, widened
        by the target's angular radius, or outside the horizontal field of view),
        ``"blocked"`` (the line of sight to the target's centre meets static geometry).
        """
        cfg = self.laser_config
        a = self.sensor_position()
        b = self.body_position(TARGET)
        v = b - a
        dist = float(np.linalg.norm(v))
        if dist > cfg.max_range:
            return "range"
        if dist > 1e-9:
            # The scanned elevation band, widened by the target's angular radius: a planar
            # (single-row) laser still sees a target whose centre is a little off its plane.
            elev = math.degrees(math.asin(max(-1.0, min(1.0, v[2] / dist))))
            spread = math.degrees(math.asin(min(1.0, self._target_radius / dist)))
            slack = 0.5 * cfg.elevation_resolution_deg + spread
            if elev < cfg.elevation_min_deg - slack or elev > cfg.elevation_max_deg + slack:
                return "fov"
            if cfg.fov_deg < 360.0:
                rel = math.atan2(v[1], v[0]) - self.heading(TRACKER)
                rel = (rel + math.pi) % (2 * math.pi) - math.pi
                if abs(math.degrees(rel)) > cfg.fov_deg / 2:
                    return "fov"
        return "" if self.segment_clear(a, b) else "blocked"

    def target_visible(self) -> bool:
        """Ground truth: the line of sight from the laser to the target's centre is clear of
        static geoms, within range, and within the sensor's field of view (no
        :meth:`target_loss_reason`)."""
        return self.target_loss_reason() == ""

    @property
    def target_radius(self) -> float:
        """The target's collision radius (m): its hull sphere in the model."""
        return self._target_radius

    def separation(self) -> float:
        """Ground truth: distance (m) between the tracker's and the target's centres."""
        return float(np.linalg.norm(self.body_position(TARGET) - self.body_position(TRACKER)))

    @property
    def safety_separation(self) -> float:
        """The near-miss threshold (m): the tracker's radius (``world.tracker.radius``), the
        target's collision radius and the world's ``safety_margin``."""
        return self.world.tracker.radius + self._target_radius + self.world.safety_margin

    # Ground truth of the stealth metric (chapter 4). The true obstacles below are held by the
    # simulation alone; no tracker sees them.

    def tracker_los(self) -> bool:
        """Ground truth, raw: the line of sight from the target to the tracker's laser is clear
        of static geoms and within the same range D_max. Symmetric: the target's view is
        omnidirectional, so this differs from :meth:`target_visible` only by the tracker's
        field of view (the ``los`` of the metrics)."""
        a = self.body_position(TARGET)
        b = self.sensor_position()
        if float(np.linalg.norm(b - a)) > self.laser_config.max_range:
            return False
        return self.segment_clear(a, b)

    @functools.cached_property
    def _occluders(self) -> Occluders | LocalOccluders | None:
        """The true obstacle footprints cut by the planar slice (boxes with 0 <= z < height),
        one convex piece per box; None for a world without ``[planar]``. A city of at least
        :data:`LOCAL_OCCLUDERS_MIN` of them is indexed instead, and served near the target
        (:class:`~aerial_vantage.sim.exposure.LocalOccluders`)."""
        if self.world.planar is None:
            return None
        z = float(self.world.planar.altitude)
        boxes = world_boxes(self.world)
        footprints = footprint_polygons(boxes)[boxes.height > z]
        if len(footprints) >= LOCAL_OCCLUDERS_MIN:
            return LocalOccluders(footprints, self.laser_config.max_range)
        return Occluders.from_geometry(footprints)

    def tracker_exposure_depth(self) -> float:
        """Ground truth: how deep (m) the tracker lies inside the target's true visibility
        region on the planar slice (line of sight from the target, range D_max, the true
        footprints at the planar altitude); 0.0 when hidden, NaN for a world without
        ``[planar]`` (chapter 4 is planar); see
        :func:`~aerial_vantage.sim.exposure.exposure_depth`."""
        occ = self._occluders
        if occ is None:
            return float("nan")
        target = self.body_position(TARGET)
        max_range = self.laser_config.max_range
        occ = occ.around(target, max_range)  # a large city's: those near the target
        return exposure_depth(self.sensor_position(), target, occ, max_range)

    def tracker_in_contact(self) -> bool:
        """True if any contact involves one of the tracker's geoms."""
        n = self.data.ncon
        if n == 0:
            return False
        c = self.data.contact
        g1 = c.geom1[:n]
        g2 = c.geom2[:n]
        tg = self._tracker_geoms
        return any(int(a) in tg or int(b) in tg for a, b in zip(g1, g2, strict=True))

    def tracker_touches_mover(self) -> bool:
        """True if a contact joins one of the tracker's geoms and a mover's."""
        n = self.data.ncon
        if n == 0 or not self._mover_geoms:
            return False
        c = self.data.contact
        tg, mg = self._tracker_geoms, self._mover_geoms
        pairs = zip(c.geom1[:n].tolist(), c.geom2[:n].tolist(), strict=True)
        return any((a in tg and b in mg) or (a in mg and b in tg) for a, b in pairs)
