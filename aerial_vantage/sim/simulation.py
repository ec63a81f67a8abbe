"""The simulation: the only place that touches MuJoCo state.

Fixed step order per control period ``dt`` (``world.dt``, 0.1 s by default), with physics
sub-steps of :data:`~aerial_vantage.world.builder.PHYSICS_TIMESTEP` (5 ms):

1. the target's motion model chooses its velocity (it may use ground truth);
2. for each physics sub-step: the movers (``[[movers]]``, kinematic) are set to their paths,
   the dynamics controllers set forces (or, in point mode, the poses are moved along v*dt),
   MuJoCo steps, and the laser casts the next group of its sweep from the tracker's pose at
   that moment;
3. ground truth for the step: contacts (collisions), target visibility.

Accessors are named (``body_position("tracker")``); nothing outside ``sim/`` indexes qpos.
"""

from __future__ import annotations

import copy
import functools
import hashlib
import math
import pickle
from collections import OrderedDict
from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import NDArray

from aerial_vantage.config import LaserConfig, WorldConfig
from aerial_vantage.errors import UserError
from aerial_vantage.sensing.casters import RayCaster
from aerial_vantage.sensing.embree_caster import HybridCaster, embree_available, embree_scene
from aerial_vantage.sensing.laser import Laser
from aerial_vantage.sensing.prism_caster import (
    PrismCaster,
    PrismCity,
    prism_city,
    segment_blocked,
)
from aerial_vantage.sensing.scan import RangeScan
from aerial_vantage.sim.dynamics import DYNAMICS_MODES, VelocityController, clip_norm
from aerial_vantage.sim.exposure import LocalOccluders, Occluders, exposure_depth
from aerial_vantage.sim.movers import MoverMotion
from aerial_vantage.sim.raycast import (
    BodyCaster,
    MujocoRayCaster,
    geomgroup,
    prism_boxes,
    segment_clear,
    upright_boxes,
)
from aerial_vantage.sim.target import make_motion
from aerial_vantage.world.builder import (
    GROUP_GROUND,
    GROUP_HELI_VISUAL,
    GROUP_STATIC,
    TARGET,
    TRACKER,
    BuiltWorld,
    build_world,
)
from aerial_vantage.world.geometry import footprint_polygons, world_boxes
from aerial_vantage.world.movers import place_movers

LASER_BACKENDS = ("mujoco", "prism", "embree")
BACKEND_CHOICES = ("auto", *LASER_BACKENDS)
"""Values of ``Simulation(backend=...)``."""


def choose_backend(
    world: WorldConfig, backend: str = "auto", laser: LaserConfig | None = None
) -> str:
    """The laser backend ``backend`` resolves to; names other than ``"auto"`` are returned
    as they are. ``world`` and ``laser`` (which overrides ``world.sensor``) do not change
    the choice today: every world's static city is boxes standing on the ground.

    ``"auto"`` is ``"prism"``: the static city cast analytically, a column of the sweep at
    a time (:mod:`aerial_vantage.sensing.prism_caster`), the helicopters by ``mj_multiRay``.
    Measured here, sense ms per control step (the laser's whole work for a scan, the tracker
    moving) with the default 32,760-ray laser in 20 groups, prism / MuJoCo / Embree:
    ``urban_blocks`` 0.63 / 1.70 / 3.08, ``maze`` 0.98 / 5.14 / 7.32, and on the bench's
    generated cities (``bench.scaling_world``) 100 buildings 0.72 / 2.20 / 3.78, 3,025 0.76
    / 2.56 / 4.88, 31,684 0.87 / 5.59 / 5.26, 99,856 1.18 / 13.1 / 5.81. The three give the
    same scans (prism and MuJoCo to 1e-13 m, Embree within 0.02 mm); ``aerial-vantage
    bench`` measures them all.
    """
    if backend != "auto":
        return backend
    return "prism"


SEGMENT_PRISM_MIN = 5_000
"""From this many static boxes, :meth:`Simulation.segment_clear` (the ground-truth line of
sight) tests a segment against the prism backend's boxes near it: about 30 us whatever the
city, where ``mj_ray``, which tests every geom, takes 24 us at 3,025 buildings, 151 at
31,684 and 450 at 99,856."""


WORLD_CACHE_SIZE = 2
"""How many worlds a process keeps compiled (the MuJoCo model, and the Embree scene of the
static city once built) for the next :class:`Simulation` of the same world: a batch worker
runs many episodes of one world, and at 100,000 buildings compiling costs seconds. 0 keeps
none."""


@dataclass
class _Compiled:
    """One world of the cache: its compiled model, and what the Embree and prism backends
    built from it."""

    built: BuiltWorld
    embree: tuple | None = None
    """(vertices, faces, face_geom, scene) of the static city, once built."""
    prism: PrismCity | None = None
    """The prism backend's boxes and their index, once built."""


_compiled: OrderedDict[bytes, _Compiled] = OrderedDict()


def _compiled_world(world: WorldConfig) -> _Compiled:
    """The compiled ``world`` from the cache (keyed by a digest of the pickled world, so
    only a world of the same content hits), compiled and kept if it is not there."""
    if WORLD_CACHE_SIZE <= 0:
        return _Compiled(build_world(world))
    try:
        key = hashlib.blake2b(pickle.dumps(world, protocol=5), digest_size=16).digest()
    except (pickle.PicklingError, TypeError, AttributeError):
        return _Compiled(build_world(world))
    entry = _compiled.pop(key, None)
    if entry is None:
        entry = _Compiled(build_world(world))
    _compiled[key] = entry
    while len(_compiled) > WORLD_CACHE_SIZE:
        _compiled.popitem(last=False)
    return entry


def clear_world_cache() -> None:
    """Forget every compiled world of this process (see :data:`WORLD_CACHE_SIZE`)."""
    _compiled.clear()


LOCAL_OCCLUDERS_MIN = 1000
"""Planar footprints from which the exposure metric indexes the city and works only near the
target (below it, one :class:`~aerial_vantage.sim.exposure.Occluders` of them all is
cheap)."""

STATIC_GROUPS = geomgroup(GROUP_GROUND, GROUP_STATIC)
"""Geom groups of the static city (ground, buildings, walls)."""
LASER_GROUPS = geomgroup(GROUP_GROUND, GROUP_STATIC, GROUP_HELI_VISUAL)
"""What the laser sees: the city and the helicopters' visual shapes."""


def _yaw_of(quat: NDArray[np.float64]) -> float:
    w, x, y, z = quat
    return math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


class Simulation:
    """Two helicopters in a MuJoCo city, with the tracker's sweeping laser.

    Parameters
    ----------
    world : WorldConfig
        The validated world.
    seed : int
        Seed of the laser noise and of the target's random motion.
    dynamics : str
        ``"dynamic"`` (forces on free bodies, default) or ``"point"`` (exactly v*dt).
    laser : LaserConfig, optional
        Overrides ``world.sensor``.
    backend : str
        Ray casting of the laser: ``"mujoco"`` (``mj_multiRay`` against every geom),
        ``"embree"`` (a BVH over the static city, MuJoCo rays for the helicopters only; needs
        ``embreex``) or ``"auto"`` (default: see :func:`choose_backend`); both give the same
        ranges within 1 mm.
    """

    def __init__(
        self,
        world: WorldConfig,
        *,
        seed: int = 0,
        dynamics: str = "dynamic",
        laser: LaserConfig | None = None,
        backend: str = "auto",
    ) -> None:
        if dynamics not in DYNAMICS_MODES:
            raise ValueError(f"dynamics must be one of {DYNAMICS_MODES}, got {dynamics!r}")
        self.world = world
        self.dynamics = dynamics
        # A compiled world may come from the cache: this simulation gets its own copy of
        # the model (changing it changes no other simulation); the spec is shared.
        self._compiled = _compiled_world(world)
        self.built = BuiltWorld(
            world, self._compiled.built.spec, copy.copy(self._compiled.built.model)
        )
        self.model = self.built.model
        self.data = mujoco.MjData(self.model)
        self.dt = float(world.dt)
        self.n_substeps = max(1, int(round(self.dt / self.model.opt.timestep)))
        self.laser_config = laser or world.sensor

        m = self.model
        self._bid = {a: self.built.body_id(a) for a in (TRACKER, TARGET)}
        self._site = {a: self.built.site_id(a) for a in (TRACKER, TARGET)}
        self._dof = {a: int(m.jnt_dofadr[m.body_jntadr[self._bid[a]]]) for a in (TRACKER, TARGET)}
        self._qpos = {a: int(m.jnt_qposadr[m.body_jntadr[self._bid[a]]]) for a in (TRACKER, TARGET)}
        self._mass = {a: float(m.body_subtreemass[self._bid[a]]) for a in (TRACKER, TARGET)}
        self._q_des = np.zeros(4)  # the attitude set-point of _apply_forces, a yaw quaternion
        self._attitude_error = np.zeros(3)
        self._tracker_geoms = set(self.built.geom_ids(TRACKER).tolist())
        self._target_radius = float(m.geom_size[m.geom(f"{TARGET}/hull").id][0])
        self.controllers = {
            TRACKER: VelocityController(world.tracker.max_speed, world.tracker.max_accel),
            TARGET: VelocityController(world.target.max_speed, world.target.max_accel),
        }
        self.motion = make_motion(
            world.target, world.planar.altitude if world.planar is not None else None
        )
        # Moving obstacles: mocap bodies set from their paths at every physics sub-step.
        self.movers = MoverMotion(place_movers(world), world_boxes(world)) if world.movers else None
        self._mover_bodies = self.built.mover_body_ids()
        self._mover_geoms = set(np.flatnonzero(np.isin(m.geom_bodyid, self._mover_bodies)).tolist())
        self.backend = choose_backend(world, backend, self.laser_config)
        self.caster = self._make_caster(self.backend)
        self.reset(seed)

    def _make_caster(self, backend: str) -> RayCaster:
        exclude = self._bid[TRACKER]
        cutoff = self.laser_config.max_range
        if backend in ("mujoco", "prism"):
            # Everything the laser sees; the prism backend casts only the helicopters by it.
            inner = MujocoRayCaster(
                self.model,
                self.data,
                LASER_GROUPS,
                exclude_body=exclude,
                cutoff=cutoff,
                moving_groups=(GROUP_HELI_VISUAL,),
            )
        if backend == "mujoco":
            return inner
        if backend == "prism":
            ids = inner.static_geoms
            if not (inner.static_fixed and upright_boxes(self.model, ids)):
                raise UserError("laser backend 'prism' needs a static city of upright boxes")

            def city() -> PrismCity:  # built once per compiled world, at the first sweep
                if self._compiled.prism is None:
                    self._compiled.prism = prism_city(prism_boxes(self.model, self.data, ids))
                return self._compiled.prism

            return PrismCaster(inner, city, cutoff)
        if backend == "embree":
            if not embree_available():
                raise UserError("laser backend 'embree' needs embreex: pip install embreex")
            dynamic = BodyCaster(
                MujocoRayCaster(
                    self.model,
                    self.data,
                    geomgroup(GROUP_HELI_VISUAL),
                    exclude_body=exclude,
                    cutoff=cutoff,
                ),
                [self._bid[TARGET], *self._mover_bodies.tolist()],
            )
            if self._compiled.embree is None:  # built once per compiled world
                vertices, faces, face_geom = self._static_triangles()
                for a in (vertices, faces, face_geom):
                    a.flags.writeable = False  # shared by every caster of this world
                scene = embree_scene(vertices, faces)
                self._compiled.embree = (vertices, faces, face_geom, scene)
            vertices, faces, face_geom, scene = self._compiled.embree
            ground = self.model.geom("ground")
            return HybridCaster(
                vertices,
                faces,
                face_geom,
                dynamic,
                ground=(float(ground.pos[2]), float(ground.size[0]), int(ground.id)),
                max_range=cutoff,
                scene=scene,
            )
        raise UserError(f"laser backend must be one of {BACKEND_CHOICES}, got {backend!r}")

    def _static_triangles(self) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.int32]]:
        """The city's boxes as triangles and each one's geom id (the ground is analytic)."""
        from aerial_vantage.world.mesh import boxes_mesh  # trimesh: only the Embree backend

        mesh = boxes_mesh(world_boxes(self.world))
        # The world body's geoms in id order, the order they were added in: the ground, then
        # the boxes as world_boxes lists them (static_geom_names).
        ids = self.built.static_geom_ids()
        ids = ids[ids != self.model.geom("ground").id]
        face_geom = np.repeat(ids, 12) if ids.size else np.zeros(0, np.int32)
        vertices = np.asarray(mesh.vertices, dtype=np.float64).reshape(-1, 3)
        faces = np.asarray(mesh.faces, dtype=np.int64).reshape(-1, 3)
        return vertices, faces, face_geom

    # ------------------------------------------------------------------ episode set-up

    def reset(self, seed: int | None = None) -> None:
        """Put both helicopters at their start poses, at rest, and reseed every random source."""
        if seed is not None:
            self.seed = int(seed)
        mujoco.mj_resetData(self.model, self.data)
        ss = np.random.SeedSequence(self.seed)
        laser_rng, target_rng = (np.random.default_rng(s) for s in ss.spawn(2))
        self.laser = Laser(
            self.laser_config,
            self.caster,
            self.built.geom_ids(TARGET),
            laser_rng,
            n_groups=self.n_substeps,
        )
        # The sub-step after which each column group is cast: one group per sub-step, or,
        # for a laser with fewer groups (one if it does not sweep, at most one per column),
        # each at the end of its share of the period.
        g, n = self.laser.n_groups, self.n_substeps
        self._group_at = [-1] * n
        for j in range(g):
            self._group_at[((j + 1) * n) // g - 1] = j
        self.motion.reset(target_rng)
        if self.movers is not None:
            # A child of its own (the third), so the laser's and target's streams, and every
            # world without movers, stay as they were.
            self.movers.reset(
                np.random.default_rng(np.random.SeedSequence(self.seed, spawn_key=(2,)))
            )
            self.data.mocap_pos[:] = self.movers.positions(np.zeros(1))[0]
        self.mover_collisions = 0
        self._mover_contact = False
        self._yaw_des = {TRACKER: 0.0, TARGET: 0.0}
        self.place(tracker=self.world.tracker.start, target=self.world.target.start)
        self.target_command = np.zeros(3)
        self.tracker_command = np.zeros(3)
        self._in_contact = False
        self.collisions = 0

    def place(self, tracker=None, target=None, tracker_yaw: float | None = None) -> None:
        """Teleport the helicopters (at rest) and update kinematics."""
        for agent, pos in ((TRACKER, tracker), (TARGET, target)):
            if pos is None:
                continue
            q = self._qpos[agent]
            self.data.qpos[q : q + 3] = np.asarray(pos, dtype=np.float64)
            self.data.qpos[q + 3 : q + 7] = [1, 0, 0, 0]
            self.data.qvel[self._dof[agent] : self._dof[agent] + 6] = 0.0
        if tracker_yaw is not None:
            self._set_yaw(TRACKER, tracker_yaw)
        mujoco.mj_forward(self.model, self.data)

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

    # ------------------------------------------------------------------ stepping

    def _set_yaw(self, agent: str, yaw: float) -> None:
        self._yaw_des[agent] = yaw
        q = self._qpos[agent]
        self.data.qpos[q + 3 : q + 7] = [math.cos(yaw / 2), 0, 0, math.sin(yaw / 2)]

    def _apply_forces(self, agent: str, v_cmd: NDArray[np.float64]) -> None:
        bid = self._bid[agent]
        d = self._dof[agent]
        yaw = self._yaw_des[agent]
        q_des, err = self._q_des, self._attitude_error
        q_des[0], q_des[3] = math.cos(yaw / 2), math.sin(yaw / 2)
        mujoco.mju_subQuat(err, self.data.xquat[bid], q_des)
        self.controllers[agent].wrench_into(
            self.data.xfrc_applied[bid],
            self._mass[agent],
            self.data.qvel[d : d + 6],
            v_cmd,
            err,
            self.data.xmat[bid].reshape(3, 3),
        )

    def step(self, tracker_velocity: NDArray[np.float64], yaw_rate: float = 0.0) -> RangeScan:
        """Advance one control period with the tracker's command; return the laser sweep
        collected during it."""
        dt = self.dt
        v_tr = clip_norm(
            np.asarray(tracker_velocity, dtype=np.float64), self.world.tracker.max_speed
        )
        if not np.all(np.isfinite(v_tr)):
            raise ValueError(f"tracker velocity command must be finite, got {tracker_velocity}")
        self.tracker_command = v_tr
        v_tg = clip_norm(
            self.motion.command(
                self.body_position(TARGET), self.body_position(TRACKER), dt, self.segment_clear
            ),
            self.world.target.max_speed,
        )
        self.target_command = v_tg
        yaw0 = self._yaw_des[TRACKER]
        if np.linalg.norm(v_tg[:2]) > 1e-6:
            self._yaw_des[TARGET] = math.atan2(v_tg[1], v_tg[0])
        self.laser.begin(self.heading(TRACKER))
        contact = False
        n = self.n_substeps
        if self.dynamics == "point":
            start = {TRACKER: self.body_position(TRACKER), TARGET: self.body_position(TARGET)}
        if self.movers is not None:
            h = self.model.opt.timestep if self.dynamics == "dynamic" else dt / n
            mover_at = self.movers.positions(self.time + h * np.arange(1, n + 1))
        mover_contact = False
        for k in range(n):
            if self.movers is not None:
                self.data.mocap_pos[:] = mover_at[k]
            self._yaw_des[TRACKER] = yaw0 + yaw_rate * dt * (k + 1) / n
            if self.dynamics == "dynamic":
                self._apply_forces(TRACKER, v_tr)
                self._apply_forces(TARGET, v_tg)
                mujoco.mj_step(self.model, self.data)
            else:
                frac = (k + 1) / n
                for agent, v in ((TRACKER, v_tr), (TARGET, v_tg)):
                    q = self._qpos[agent]
                    self.data.qpos[q : q + 3] = start[agent] + v * dt * frac
                    self._set_yaw(agent, self._yaw_des[agent])
                    d = self._dof[agent]
                    self.data.qvel[d : d + 3] = v
                    self.data.qvel[d + 3 : d + 6] = 0.0
                self.data.time += dt / n
                mujoco.mj_forward(self.model, self.data)
            contact = contact or self.tracker_in_contact()
            if self.movers is not None:
                mover_contact = mover_contact or self.tracker_touches_mover()
            if self._group_at[k] >= 0:
                self.laser.cast_group(self._group_at[k], self.sensor_position(), self.time)
        if contact and not self._in_contact:
            self.collisions += 1
        self._in_contact = contact
        if mover_contact and not self._mover_contact:
            self.mover_collisions += 1
        self._mover_contact = mover_contact
        return self.laser.finish()

    def warnings(self) -> list[str]:
        """MuJoCo warnings raised so far (e.g. instabilities), as text."""
        out = []
        for i, w in enumerate(self.data.warning):
            if w.number:
                out.append(f"{mujoco.mjtWarning(i).name}: {w.number}")
        return out
