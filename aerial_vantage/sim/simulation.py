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

:class:`Simulation` (this module) builds the world and its laser caster and sets an episode
up; what it holds and the queries on it (named accessors, ground truth) are in
:mod:`.state`, its stepping in :mod:`.stepping`.
"""

from __future__ import annotations

import copy
import hashlib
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
from aerial_vantage.sensing.prism_caster import PrismCaster, PrismCity, prism_city
from aerial_vantage.sim.dynamics import DYNAMICS_MODES, VelocityController
from aerial_vantage.sim.movers import MoverMotion
from aerial_vantage.sim.raycast import (
    BodyCaster,
    MujocoRayCaster,
    geomgroup,
    prism_boxes,
    upright_boxes,
)
from aerial_vantage.sim.stepping import Stepping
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
from aerial_vantage.world.geometry import world_boxes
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


LASER_GROUPS = geomgroup(GROUP_GROUND, GROUP_STATIC, GROUP_HELI_VISUAL)
"""What the laser sees: the city and the helicopters' visual shapes."""


class Simulation(Stepping):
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
