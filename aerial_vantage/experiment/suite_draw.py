"""Drawing a suite family's episodes: each episode's world from its own seed
(:func:`episode_seed`, :func:`draw_world`), as :mod:`~aerial_vantage.experiment.suite_file`
describes -- the city, the target's route, the starts, the speeds, the sensor noise, and the
crowd of movers and the own-pose noise from children of the seed of their own.
"""

from __future__ import annotations

import dataclasses
import tomllib
import zlib
from typing import Any

import numpy as np

from aerial_vantage.config import (
    LaserConfig,
    PlanarConfig,
    WorldConfig,
)
from aerial_vantage.errors import WorldFileError
from aerial_vantage.experiment.suite_file import (
    FamilyConfig,
    MoversFamily,
    Range,
    SuiteConfig,
)
from aerial_vantage.world.world_file import load_world, parse_world
from aerial_vantage.world.world_writer import world_to_toml

# --------------------------------------------------------------------------------------
# Drawing episodes
# --------------------------------------------------------------------------------------


def episode_seed(suite: SuiteConfig, family: FamilyConfig, k: int) -> np.random.SeedSequence:
    """The seed sequence of episode ``k`` of ``family``: (suite seed, CRC-32 of the family's
    name, k), so that families and episodes draw independent streams."""
    tag = zlib.crc32(family.name.encode("utf-8"))
    return np.random.SeedSequence([int(suite.seed), int(tag), int(k)])


def _draw(rng: np.random.Generator, r: Range) -> float:
    lo, hi = r
    return float(lo) if lo == hi else float(rng.uniform(lo, hi))


def _draw_int(rng: np.random.Generator, r: tuple[int, int]) -> int:
    return int(rng.integers(r[0], r[1] + 1))


def _merged(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    """A ``[detector]`` table with ``over``'s keys over ``base``'s, sub-table by sub-table."""
    out = dict(base)
    for key, value in over.items():
        out[key] = {**out.get(key, {}), **value} if isinstance(value, dict) else value
    return out


def _sensor(base: LaserConfig, rng: np.random.Generator, draws: dict[str, Any]) -> LaserConfig:
    values: dict[str, Any] = {}
    for key, r in draws.items():
        if isinstance(r, bool | str):
            values[key] = r
        else:
            value = _draw(rng, r)
            values[key] = round(value, 4) if key in ("noise_sigma", "dropout") else value
    return dataclasses.replace(base, **values)


def _draw_rounded(rng: np.random.Generator, r: Range, digits: int) -> float:
    """A draw from ``r`` rounded to ``digits`` decimals, kept within ``r``."""
    return float(min(max(round(_draw(rng, r), digits), r[0]), r[1]))


def _family_index(suite: SuiteConfig, family: FamilyConfig) -> int | str:
    """The family's index in the suite file, for messages (its name if it is not there)."""
    return suite.families.index(family) if family in suite.families else repr(family.name)


def _pick(rng: np.random.Generator, options: tuple[str, ...]) -> str:
    """One of ``options``, uniformly (no draw when there is only one)."""
    return options[0] if len(options) == 1 else options[int(rng.integers(len(options)))]


def _with_odometry(
    world: WorldConfig, family: FamilyConfig, rng: np.random.Generator
) -> WorldConfig:
    """``world`` with the family's own-pose noise drawn into its ``[tracker]``."""
    tracker = world.tracker
    if family.odometry_sigma is not None:
        tracker = dataclasses.replace(
            tracker, odometry_sigma=_draw_rounded(rng, family.odometry_sigma, 4)
        )
    if family.odometry_drift is not None:
        tracker = dataclasses.replace(
            tracker, odometry_drift=_draw_rounded(rng, family.odometry_drift, 4)
        )
    return dataclasses.replace(world, tracker=tracker)


def _with_movers(
    world: WorldConfig,
    family: FamilyConfig,
    spec: MoversFamily,
    rng: np.random.Generator,
    source: str,
    key: str,
) -> WorldConfig:
    """``world`` with a crowd drawn by ``spec`` after its own movers: per mover its motion,
    shape, size, speed and (a random one) its placement seed, then the crossings' paths. A
    crowd that cannot be placed is a WorldFileError naming ``source`` and ``key``."""
    from aerial_vantage.world.crowds import TARGET_SIZED, MoverDraw, crowd_movers
    from aerial_vantage.world.movers import place_movers

    count = _draw_int(rng, spec.count)
    look_alikes = round(spec.target_sized * count)
    drawn = []
    for j in range(count):
        motion = _pick(rng, spec.motions)
        if j < look_alikes:
            shape, size = "box", TARGET_SIZED
        else:
            shape = _pick(rng, spec.shapes)
            if shape == "sphere":
                size = (_draw_rounded(rng, spec.size, 2),) * 3
            else:
                x, y, z = (_draw_rounded(rng, spec.size, 2) for _ in range(3))
                size = (x, y, z)
        speed = _draw_rounded(rng, spec.speed, 2)
        seed = int(rng.integers(2**31)) if motion == "random" else 0
        drawn.append(MoverDraw(shape, size, speed, motion, seed))
    if world.planar is not None:
        altitudes = (world.planar.altitude, world.planar.altitude)
    else:
        altitudes = spec.altitude or family.altitude
    try:
        crowded = dataclasses.replace(
            world, movers=world.movers + crowd_movers(rng, world, drawn, altitudes)
        )
        place_movers(crowded)  # the random ones, by their seeds
    except WorldFileError as err:
        where = world.name if err.key in (None, "movers") else f"{world.name} {err.key}"
        raise WorldFileError(source, key, f"episode {where}: {err.expected}") from None
    return crowded


def draw_world(
    suite: SuiteConfig, family: FamilyConfig, k: int, world_index: int = 0
) -> tuple[WorldConfig, int]:
    """Episode ``k`` of ``family``: its world (named ``FAMILY-kkk``, or
    ``FAMILY-WORLD-kkk`` in a worlds family) and its simulation seed, both from
    :func:`episode_seed`. The world is validated as a world file would be (it is written to
    the suite's output and reruns alone)."""
    from aerial_vantage.world.scenarios import Agents, Rooms, StreetCity, rooms_world, street_world

    # The first two children as ever; the third and fourth only for the keys that use them.
    draw_ss, sim_ss, movers_ss, odometry_ss = episode_seed(suite, family, k).spawn(4)
    rng = np.random.default_rng(draw_ss)
    sim_seed = int(sim_ss.generate_state(1)[0])
    description = f"Episode {k} of family {family.name!r} of suite {suite.name!r}."
    if family.description:
        description = f"{family.description} {description}"
    margin: dict[str, Any] = (
        {} if family.safety_margin is None else {"safety_margin": family.safety_margin}
    )
    planar = PlanarConfig(family.planar_altitude) if family.planar_altitude is not None else None
    if family.worlds:
        base = load_world(family.worlds[world_index])
        target = base.target
        if family.motion is not None:
            target = dataclasses.replace(target, motion=family.motion)
        tracker = base.tracker
        if family.speed_ratio is not None:
            target = dataclasses.replace(
                target, max_speed=round(_draw(rng, family.speed_ratio) * tracker.max_speed, 4)
            )
        world = dataclasses.replace(
            base,
            name=f"{family.name}-{base.name}-{k:03d}",
            description=description,
            steps=family.steps,
            target=target,
            sensor=_sensor(base.sensor, rng, family.sensor),
            planar=base.planar if planar is None else planar,
            **margin,
        )
    else:
        V = round(_draw(rng, family.max_speed), 3)
        agents = Agents(
            tracker_speed=V,
            target_speed=round(_draw(rng, family.speed_ratio or (0.65, 0.65)) * V, 4),
            motion=family.motion or "route",
            start_distance=_draw(rng, family.start_distance),
            corner_clearance=_draw(rng, family.corner_clearance),
            legs=_draw_int(rng, family.legs),
            altitudes=family.altitude,
        )
        c = family.city
        sensor = _sensor(LaserConfig(), rng, family.sensor)
        name = f"{family.name}-{k:03d}"
        if c["kind"] == "rooms":
            rooms = Rooms(
                rooms=(_draw_int(rng, c["rooms"]), _draw_int(rng, c["rooms"])),
                room_size=round(_draw(rng, c["room_size"]), 2),
                door_width=round(_draw(rng, c["door_width"]), 2),
                openness=_draw(rng, c["openness"]),
                loops=_draw(rng, c["loops"]),
            )
            world = rooms_world(
                name,
                rng,
                rooms,
                agents,
                dt=suite.dt,
                steps=family.steps,
                sensor=sensor,
                planar=planar or PlanarConfig(1.0),
                description=description,
            )
        else:
            city = StreetCity(
                kind=c["kind"],
                blocks=(_draw_int(rng, c["blocks"]), _draw_int(rng, c["blocks"])),
                block_size=round(_draw(rng, c["block_size"]), 2),
                street_width=round(_draw(rng, c["street_width"]), 2),
                height_range=c["height_range"],
                fill=_draw(rng, c["fill"]),
                seed=int(rng.integers(2**31)),
            )
            world = street_world(
                name,
                rng,
                city,
                agents,
                dt=suite.dt,
                steps=family.steps,
                sensor=sensor,
                planar=planar,
                description=description,
            )
        world = dataclasses.replace(world, **margin)
    if family.odometry_sigma is not None or family.odometry_drift is not None:
        world = _with_odometry(world, family, np.random.default_rng(odometry_ss))
    if family.movers is not None:
        world = _with_movers(
            world,
            family,
            family.movers,
            np.random.default_rng(movers_ss),
            suite.source,
            f"family[{_family_index(suite, family)}].movers",
        )
    if family.detector:
        world = dataclasses.replace(world, detector=_merged(world.detector, family.detector))
    # Validated as its world file will be read back (placement, speeds, sensor bounds).
    checked = parse_world(tomllib.loads(world_to_toml(world)), f"{suite.source}: {world.name}")
    return dataclasses.replace(checked, source=suite.source), sim_seed
