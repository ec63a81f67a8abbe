"""World file -> MuJoCo model, built with ``mujoco.MjSpec`` (no XML strings).

The static city (ground plane, buildings, walls) is added to the world body; the helicopter
model of ``models/helicopter/model.xml`` is attached twice, under the prefixes ``tracker/``
and ``target/``, at the start poses. Geom groups:

* group 0 — the ground plane;
* group 1 — buildings and walls (static);
* group 2 — the helicopters' visual geoms (what the laser sees of them);
* group 3 — the helicopters' collision spheres (invisible to the laser).

Moving obstacles (``[[movers]]``, :func:`~aerial_vantage.world.movers.place_movers`) are mocap
bodies ``mover0, mover1, ...`` (kinematic: the simulation sets their poses, nothing pushes
them), each with one geom in group 2, so the laser sees them as it sees the helicopters (the
moving part of a sweep) and renderers draw them. The geom collides with the tracker (its
contacts are ``collisions`` like the city's); an ``exclude`` pair keeps it off the target.

The two helicopters never touch each other: an ``exclude`` pair of their bodies drops every
contact between them (the fair rule of the benchmark: a tracker must not stall the target
with its body). Each still collides with the static city, and the tracker's contacts with it
are the ``collisions`` of the metrics.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from aerial_vantage import bounds
from aerial_vantage.config import WorldConfig
from aerial_vantage.world.geometry import ObstacleBoxes, world_boxes

PHYSICS_TIMESTEP = bounds.PHYSICS_TIMESTEP
"""Physics step (s): small enough for stable contacts of the 0.5 m hull spheres."""

GROUP_GROUND = 0
GROUP_STATIC = 1
GROUP_HELI_VISUAL = 2
GROUP_HELI_COLLISION = 3

TRACKER = "tracker"
TARGET = "target"
AGENTS = (TRACKER, TARGET)

_AGENT_RGBA = {TRACKER: (0.15, 0.75, 0.3, 1.0), TARGET: (0.2, 0.4, 0.95, 1.0)}
BUILDING_RGBA = (0.72, 0.72, 0.78, 1.0)
WALL_RGBA = (0.62, 0.45, 0.4, 1.0)
MOVER_RGBA = (0.95, 0.55, 0.1, 1.0)


def models_dir() -> Path:
    """The bundled ``models/`` directory (shipped as package data)."""
    here = Path(__file__).resolve().parent.parent / "data" / "models"
    if not here.is_dir():
        raise FileNotFoundError(f"bundled models not found at {here}")
    return here


def helicopter_path() -> Path:
    """Path of the helicopter MJCF model."""
    return models_dir() / "helicopter" / "model.xml"


def world_extent(world: WorldConfig, boxes: ObstacleBoxes | None = None) -> float:
    """Half side (m) of a square around the origin holding the city and both start points
    (``boxes``: :func:`world_boxes` of ``world``, if already known)."""
    pts = [abs(c) for c in (*world.tracker.start[:2], *world.target.start[:2])]
    for wp in world.target.waypoints:
        pts += [abs(wp[0]), abs(wp[1])]
    boxes = world_boxes(world) if boxes is None else boxes
    if len(boxes):
        r = np.hypot(boxes.half[:, 0], boxes.half[:, 1])
        pts.append(float((np.abs(boxes.center) + r[:, None]).max()))
    return max(pts, default=0.0) + 40.0


def static_geom_names(world: WorldConfig) -> list[str]:
    """MuJoCo geom names of the static boxes, in :func:`world_boxes` order (buildings, then
    walls): ``building0, building1, ..., wall0, ...``."""
    return [f"building{i}" for i in range(len(world.buildings))] + [
        f"wall{i}" for i in range(len(world.walls))
    ]


def _yaw_quat(yaw: float) -> list[float]:
    return [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]


def build_spec(world: WorldConfig) -> mujoco.MjSpec:
    """The MjSpec of ``world``: ground, static boxes, lights, cameras and both helicopters."""
    spec = mujoco.MjSpec()
    spec.modelname = world.name
    spec.option.timestep = PHYSICS_TIMESTEP
    # With sleep enabled, mj_kinematics leaves the static geoms (fixed to the world) alone:
    # without it, it recomputes every building's pose at every physics sub-step (1 ms per
    # sub-step at 100,000 buildings). The helicopters never sleep (below), so nothing else
    # changes.
    spec.option.enableflags |= mujoco.mjtEnableBit.mjENBL_SLEEP
    spec.visual.global_.offwidth = 1280
    spec.visual.global_.offheight = 720
    spec.visual.map.zfar = 400.0
    boxes = world_boxes(world)
    extent = world_extent(world, boxes)
    wb = spec.worldbody

    spec.add_texture(
        name="grid",
        type=mujoco.mjtTexture.mjTEXTURE_2D,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
        rgb1=[0.32, 0.36, 0.33],
        rgb2=[0.28, 0.32, 0.29],
        width=512,
        height=512,
    )
    spec.add_material(
        name="ground", textures=["", "grid"], texrepeat=[extent / 5, extent / 5], reflectance=0.0
    )
    wb.add_geom(
        name="ground",
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[extent, extent, 0.1],
        material="ground",
        group=GROUP_GROUND,
    )
    # (Python floats per box: indexing the arrays box by box costs more than the geoms.)
    half, center = boxes.half.tolist(), boxes.center.tolist()
    height, yaw = boxes.height.tolist(), boxes.yaw.tolist()
    for j, name in enumerate(static_geom_names(world)):
        rgba = BUILDING_RGBA if name.startswith("building") else WALL_RGBA
        h = height[j]
        wb.add_geom(
            name=name,
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[*half[j], h / 2],
            pos=[*center[j], h / 2],
            quat=_yaw_quat(yaw[j]),
            rgba=list(rgba),
            group=GROUP_STATIC,
        )

    wb.add_light(
        name="sun",
        pos=[0, 0, 150],
        dir=[0.3, 0.2, -1],
        type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL,
        castshadow=0,
        diffuse=[0.7, 0.7, 0.7],
    )
    wb.add_light(
        name="fill",
        pos=[0, 0, 80],
        dir=[-0.2, -0.3, -1],
        type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL,
        castshadow=0,
        diffuse=[0.3, 0.3, 0.3],
    )
    wb.add_camera(
        name="overview", pos=[0, -1.2 * extent, 0.9 * extent], xyaxes=[1, 0, 0, 0, 0.6, 0.8]
    )

    for agent, start in ((TRACKER, world.tracker.start), (TARGET, world.target.start)):
        # A fresh child spec per attachment: attaching moves the body out of its spec.
        heli = mujoco.MjSpec.from_file(str(helicopter_path()))
        frame = wb.add_frame(pos=list(start))
        body = frame.attach_body(heli.body("helicopter"), f"{agent}/", "")
        body.gravcomp = 1.0
        body.sleep = mujoco.mjtSleepPolicy.mjSLEEP_NEVER  # a hovering helicopter stays live
        for geom in body.geoms:
            if geom.name.endswith(("fuselage", "tail_boom", "tail_fin")):
                geom.material = ""
                geom.rgba = list(_AGENT_RGBA[agent])
    # An exclude pair rather than contype/conaffinity bits: it names exactly the one pair
    # that must not touch and leaves the bits (and so every contact with the city) alone.
    spec.add_exclude(bodyname1=f"{TRACKER}/helicopter", bodyname2=f"{TARGET}/helicopter")
    _add_movers(spec, world)
    tracker_body = spec.body(f"{TRACKER}/helicopter")
    tracker_body.add_camera(
        name="chase",
        mode=mujoco.mjtCamLight.mjCAMLIGHT_TRACKCOM,
        pos=[-9.0, -9.0, 6.0],
        xyaxes=[0.7071, -0.7071, 0, 0.3, 0.3, 0.9055],
    )
    return spec


def _add_movers(spec: mujoco.MjSpec, world: WorldConfig) -> None:
    """One mocap body per placed mover, at its start, with one box or sphere geom."""
    if not world.movers:
        return
    from aerial_vantage.world.movers import place_movers

    for mover in place_movers(world):
        body = spec.worldbody.add_body(name=mover.name, mocap=True, pos=mover.path[0].tolist())
        sphere = mover.config.shape == "sphere"
        body.add_geom(
            name=mover.name,
            type=mujoco.mjtGeom.mjGEOM_SPHERE if sphere else mujoco.mjtGeom.mjGEOM_BOX,
            size=mover.half.tolist(),
            rgba=list(MOVER_RGBA),
            group=GROUP_HELI_VISUAL,
        )
        spec.add_exclude(bodyname1=mover.name, bodyname2=f"{TARGET}/helicopter")


@dataclass
class BuiltWorld:
    """A compiled world: the spec, the model, and named ids."""

    world: WorldConfig
    spec: mujoco.MjSpec
    model: mujoco.MjModel

    def body_id(self, agent: str) -> int:
        """Body id of ``"tracker"`` or ``"target"``."""
        return self.model.body(f"{agent}/helicopter").id

    def site_id(self, agent: str) -> int:
        """Id of the agent's laser site."""
        return self.model.site(f"{agent}/laser").id

    def geom_ids(self, agent: str) -> np.ndarray:
        """All geom ids of the agent's body."""
        bid = self.body_id(agent)
        return np.flatnonzero(self.model.geom_bodyid == bid).astype(np.int32)

    def mover_body_ids(self) -> np.ndarray:
        """Body ids of the movers (``mover0, mover1, ...``, the world's only mocap bodies), in
        the order of their mocap ids."""
        ids = np.flatnonzero(self.model.body_mocapid >= 0)
        return ids[np.argsort(self.model.body_mocapid[ids])].astype(np.int32)

    def static_geom_ids(self) -> np.ndarray:
        """Ids of the ground, buildings and walls."""
        return np.flatnonzero(self.model.geom_bodyid == 0).astype(np.int32)


def build_world(world: WorldConfig) -> BuiltWorld:
    """Compile ``world`` into a MuJoCo model."""
    spec = build_spec(world)
    model = spec.compile()
    return BuiltWorld(world, spec, model)
