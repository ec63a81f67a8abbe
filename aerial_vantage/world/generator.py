"""Procedural cities: the ``[generator]`` block of a world file, and whole generated worlds.

The urban scenes of section 5.5.2 (figs. 5.13-5.16): box buildings of various footprints and
heights separated by streets and alleys, and a target path that turns corners around them
below the roofs nearby, so that the buildings occlude it.

Layout symbols
--------------
n_x, n_y : blocks along x and y
b        : block side (m)
w        : street width (m)
P = b + w: pitch of the street grid (m)
X_k      : street centre lines x = (k - n_x / 2) P, k = 0..n_x (likewise Y_k); block (i, j)
           is centred at ((i - (n_x - 1) / 2) P, (j - (n_y - 1) / 2) P), so the city is
           centred on the origin and every street keeps its full width w.

Everything is deterministic for a given seed or ``numpy.random.Generator``; coordinates are
rounded to the centimetre so that generated files read well.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, fields

import numpy as np
import shapely

from aerial_vantage.config import (
    BuildingConfig,
    GeneratorConfig,
    TargetConfig,
    TrackerConfig,
    WorldConfig,
)
from aerial_vantage.errors import UserError
from aerial_vantage.world.geometry import footprint_polygons, obstacle_boxes, segment_clearance

CITY_KINDS = ("grid", "jittered")
"""Layout kinds of :func:`generate_city`."""

_CM = 0.01
"""Rounding step (m) of generated coordinates; also the safety gap kept inside each lot so
that rounding never pushes a footprint out of it."""


def street_lines(
    blocks: tuple[int, int], block_size: float, street_width: float
) -> tuple[np.ndarray, np.ndarray]:
    """Street centre lines X_k = (k - n_x / 2) P and Y_k = (k - n_y / 2) P.

    Returns
    -------
    (n_x + 1,) float64, (n_y + 1,) float64
        x of the streets running along y, and y of the streets running along x (m); the first
        and last are the streets around the city.
    """
    n_x, n_y = blocks
    P = block_size + street_width
    return (np.arange(n_x + 1) - n_x / 2) * P, (np.arange(n_y + 1) - n_y / 2) * P


def block_centers(blocks: tuple[int, int], block_size: float, street_width: float) -> np.ndarray:
    """Centres of the blocks, row by row (j outer, i inner).

    Returns
    -------
    (n_x * n_y, 2) float64
        ((i - (n_x - 1) / 2) P, (j - (n_y - 1) / 2) P) in m.
    """
    n_x, n_y = blocks
    P = block_size + street_width
    i, j = np.meshgrid(np.arange(n_x), np.arange(n_y))
    return np.column_stack([(i.ravel() - (n_x - 1) / 2) * P, (j.ravel() - (n_y - 1) / 2) * P])


PROGRESS_DELAY_S = 2.0
"""A city that takes longer than this to build shows a progress bar (on a terminal)."""


def _progress(items: Iterable, total: int, desc: str) -> Iterator:
    """``items``, with a tqdm bar on stderr once building takes :data:`PROGRESS_DELAY_S`
    (only when stderr is a terminal: ``disable=None``)."""
    from tqdm import tqdm

    return iter(
        tqdm(
            items,
            total=total,
            desc=desc,
            unit="block",
            delay=PROGRESS_DELAY_S,
            disable=None,
            leave=False,
            file=sys.stderr,
        )
    )


def _round(x: np.ndarray | list[float]) -> list[float]:
    """Values rounded to the centimetre (Python's correctly rounded ``round``, so that they
    print as short decimals)."""
    return [round(float(v), 2) for v in np.ravel(x)]


def _fit_in_lot(
    rng: np.random.Generator,
    lot: tuple[float, float, float, float],
    frac: tuple[float, float],
    max_yaw_deg: float,
) -> tuple[tuple[float, float], tuple[float, float], float]:
    """A box footprint inside the rectangle ``lot`` = (x0, y0, x1, y1).

    The box's sides are a random fraction (in ``frac``) of the lot's, its yaw is uniform in
    ±``max_yaw_deg``; it is then shrunk until its axis-aligned bounding box
    (s_x |cos psi| + s_y |sin psi|, s_x |sin psi| + s_y |cos psi|) fits, and shifted at random
    within the slack that is left.

    Returns
    -------
    center (x, y), size (s_x, s_y) and yaw (deg), rounded to the centimetre.
    """
    x0, y0, x1, y1 = lot
    L_x, L_y = x1 - x0 - 2 * _CM, y1 - y0 - 2 * _CM
    s_x, s_y = rng.uniform(*frac) * L_x, rng.uniform(*frac) * L_y
    yaw_deg = rng.uniform(-max_yaw_deg, max_yaw_deg) if max_yaw_deg > 0 else 0.0
    cos, sin = abs(math.cos(math.radians(yaw_deg))), abs(math.sin(math.radians(yaw_deg)))
    shrink = min(1.0, L_x / (s_x * cos + s_y * sin), L_y / (s_x * sin + s_y * cos))
    s_x, s_y = math.floor(s_x * shrink / _CM) * _CM, math.floor(s_y * shrink / _CM) * _CM
    e_x, e_y = s_x * cos + s_y * sin, s_x * sin + s_y * cos
    o_x = rng.uniform(-1.0, 1.0) * max(L_x - e_x, 0.0) / 2
    o_y = rng.uniform(-1.0, 1.0) * max(L_y - e_y, 0.0) / 2
    # Round the offset towards the lot centre so the slack only grows.
    o_x, o_y = math.trunc(o_x / _CM) * _CM, math.trunc(o_y / _CM) * _CM
    c = _round([(x0 + x1) / 2 + o_x, (y0 + y1) / 2 + o_y])
    return (c[0], c[1]), (round(s_x, 2), round(s_y, 2)), round(float(yaw_deg), 2)


def generate_city(
    rng_or_seed: np.random.Generator | int,
    *,
    kind: str = "grid",
    blocks: tuple[int, int] = (4, 4),
    block_size: float = 20.0,
    street_width: float = 10.0,
    height_range: tuple[float, float] = (6.0, 30.0),
    fill: float = 0.8,
) -> list[BuildingConfig]:
    """Buildings of a city of n_x x n_y blocks separated by streets of width w.

    Each block holds one building with probability ``fill`` (an empty block is an open
    square), of height uniform in ``height_range``. ``"grid"``: the building covers its whole
    block (b x b). ``"jittered"``: its sides are 55-100 % of the block's, it is turned by up
    to ±15 deg and shifted within the block. Either way every building stays inside its
    block, so all streets keep their full width (see :func:`street_lines`).

    Parameters
    ----------
    rng_or_seed : numpy.random.Generator or int
        Source of randomness (a seed is turned into ``numpy.random.default_rng(seed)``).
    kind : {"grid", "jittered"}
    blocks : (int, int)
        n_x, n_y >= 1.
    block_size, street_width : float
        b > 0 and w > 0 (m).
    height_range : (float, float)
        0 < lo <= hi (m).
    fill : float
        In [0, 1].

    Returns
    -------
    list[BuildingConfig]
        Buildings in block order (j outer, i inner), empty blocks skipped.
    """
    if kind not in CITY_KINDS:
        raise ValueError(f"kind: expected one of {CITY_KINDS}, got {kind!r}")
    n_x, n_y = blocks
    if n_x < 1 or n_y < 1:
        raise ValueError(f"blocks: expected two integers >= 1, got {blocks}")
    if block_size <= 0 or street_width <= 0:
        raise ValueError(
            f"block_size, street_width: expected > 0, got {block_size}, {street_width}"
        )
    lo, hi = height_range
    if not 0 < lo <= hi:
        raise ValueError(f"height_range: expected 0 < lo <= hi, got {height_range}")
    if not 0.0 <= fill <= 1.0:
        raise ValueError(f"fill: expected a probability in [0, 1], got {fill}")
    rng = np.random.default_rng(rng_or_seed)
    b = block_size
    centres = block_centers(blocks, block_size, street_width)
    occupied = rng.random(len(centres)) < fill
    heights = _round(rng.uniform(lo, hi, len(centres)))
    buildings = []
    blocks_iter = zip(centres, occupied, heights, strict=True)
    for (cx, cy), full, h in _progress(blocks_iter, len(centres), "city"):
        if not full:
            continue
        if kind == "grid":
            buildings.append(BuildingConfig(center=(float(cx), float(cy)), size=(b, b, float(h))))
        else:
            lot = (cx - b / 2, cy - b / 2, cx + b / 2, cy + b / 2)
            c, s, yaw = _fit_in_lot(rng, lot, (0.55, 1.0), 15.0)
            buildings.append(BuildingConfig(center=c, size=(s[0], s[1], float(h)), yaw_deg=yaw))
    return buildings


def city_from_config(generator: GeneratorConfig) -> list[BuildingConfig]:
    """The buildings of a world file's ``[generator]`` block (see :func:`generate_city`)."""
    return generate_city(
        generator.seed,
        kind=generator.kind,
        blocks=generator.blocks,
        block_size=generator.block_size,
        street_width=generator.street_width,
        height_range=generator.height_range,
        fill=generator.fill,
    )


# --------------------------------------------------------------------------------------
# Whole generated worlds
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class WorldOptions:
    """Options of :func:`generate_world` (all have defaults)."""

    blocks: tuple[int, int] = (5, 5)
    """Blocks n_x, n_y (>= 3 each, so that the interior street crossings form a grid)."""
    block_size: float = 20.0
    """Block side b (m)."""
    street_width: float = 10.0
    """Street width w (m)."""
    height_range: tuple[float, float] = (8.0, 40.0)
    """Building heights (m), drawn log-uniformly so that low buildings are more common."""
    square_probability: float = 0.15
    """Probability that a block is an open square (at least one block is)."""
    split_probability: float = 0.5
    """Probability that a block is split into lots by alleys (at least one block is)."""
    alley_width: tuple[float, float] = (4.0, 7.0)
    """Alley widths (m), uniform in this range."""
    legs: int = 5
    """Straight legs of the target path (legs - 1 corners)."""
    altitude_range: tuple[float, float] = (3.0, 12.0)
    """Target altitudes (m); each waypoint is also kept below 0.8 x the lowest roof along its
    legs, so that the buildings occlude it."""
    target_speed: float = 2.0
    """Target speed bound V' (m/s)."""
    speed_ratio: float = 1.5
    """Tracker speed bound V = speed_ratio V' (>= 1, section 5.1.1)."""
    tracker_gap: float = 8.0
    """The tracker starts this far behind the target along its first leg (m)."""
    margin: float = 2.0
    """Minimum horizontal clearance (m) of the path from every footprint."""
    dt: float = 0.1
    """Control period (s)."""


def _options(opts: dict) -> WorldOptions:
    """WorldOptions from keyword options; unknown names or impossible values -> UserError."""
    known = {f.name for f in fields(WorldOptions)}
    unknown = sorted(set(opts) - known)
    if unknown:
        raise UserError(
            f"generate: unknown option {unknown[0]!r}; expected one of {', '.join(sorted(known))}"
        )
    o = WorldOptions(**opts)
    checks = [
        (min(o.blocks) >= 3, "blocks", "two integers >= 3"),
        (o.block_size > 0 and o.street_width > 2 * o.margin, "street_width", "> 2 x margin"),
        (0 < o.height_range[0] <= o.height_range[1], "height_range", "0 < lo <= hi"),
        (0 <= o.square_probability < 1, "square_probability", "a probability in [0, 1)"),
        (0 <= o.split_probability <= 1, "split_probability", "a probability in [0, 1]"),
        (
            0 < o.alley_width[0] <= o.alley_width[1] < o.block_size / 2,
            "alley_width",
            "0 < lo <= hi < b / 2",
        ),
        (o.legs >= 1, "legs", "an integer >= 1"),
        (0 < o.altitude_range[0] <= o.altitude_range[1], "altitude_range", "0 < lo <= hi"),
        (o.target_speed > 0, "target_speed", "> 0"),
        (o.speed_ratio >= 1, "speed_ratio", ">= 1"),
        (0 < o.tracker_gap < o.block_size, "tracker_gap", "0 < gap < block_size"),
        (o.margin >= 0 and o.dt > 0, "margin/dt", "margin >= 0 and dt > 0"),
    ]
    for ok, name, expected in checks:
        if not ok:
            raise UserError(f"generate: option {name}: expected {expected}")
    return o


def _lots(
    rng: np.random.Generator, o: WorldOptions, cx: float, cy: float, split: bool
) -> list[tuple]:
    """The lots (x0, y0, x1, y1) of the block centred at (cx, cy): the whole block, or the
    block cut by one alley (along x or y) or by two crossing alleys."""
    b = o.block_size
    xs, ys = [(cx - b / 2, cx + b / 2)], [(cy - b / 2, cy + b / 2)]
    if split:
        way = rng.integers(3)
        for axis, spans, c in ((0, xs, cx), (1, ys, cy)):
            if way == 2 or way == axis:
                a = rng.uniform(*o.alley_width)
                cut = c + rng.uniform(-0.15, 0.15) * b
                spans[:] = [(c - b / 2, cut - a / 2), (cut + a / 2, c + b / 2)]
    return [(x0, y0, x1, y1) for x0, x1 in xs for y0, y1 in ys]


def _walk(rng: np.random.Generator, o: WorldOptions) -> list[tuple[int, int]]:
    """A path over the interior street crossings (i, j), 1 <= i < n_x, 1 <= j < n_y, so that
    blocks line both sides of every leg: it turns left or right after every leg of one
    (70 %) or two blocks, never running a street twice. Random restarts until a walk of
    ``legs`` legs is found."""
    n_x, n_y = o.blocks
    steps = ((1, 0), (0, 1), (-1, 0), (0, -1))
    for _ in range(1000):
        node = (int(rng.integers(1, n_x)), int(rng.integers(1, n_y)))
        heading = int(rng.integers(4))
        nodes, used = [node], set[frozenset[tuple[int, int]]]()
        for leg in range(o.legs):
            if leg == 0:
                options = [heading, (heading + 1) % 4, (heading + 2) % 4, (heading + 3) % 4]
            else:
                turn = 1 if rng.random() < 0.5 else -1
                options = [(heading + turn) % 4, (heading - turn) % 4]
            first = 2 if rng.random() < 0.3 else 1
            moved = False
            for h in options:
                for n in dict.fromkeys((first, 1)):
                    cells = [
                        (node[0] + k * steps[h][0], node[1] + k * steps[h][1]) for k in range(n + 1)
                    ]
                    edges = {frozenset(e) for e in zip(cells[:-1], cells[1:], strict=True)}
                    end = cells[-1]
                    if 1 <= end[0] < n_x and 1 <= end[1] < n_y and not edges & used:
                        used |= edges
                        node, heading, moved = end, h, True
                        break
                if moved:
                    break
            if not moved:
                break
            nodes.append(node)
        if len(nodes) == o.legs + 1:
            return nodes
    raise UserError(
        f"generate: no street walk of {o.legs} legs fits in a {n_x}x{n_y} city; "
        "use more blocks or fewer legs"
    )


def generate_world(seed: int, **opts: object) -> WorldConfig:
    """A complete, valid world: a city with varied buildings, alleys and open squares, and a
    target path along its streets that turns corners below the roofs nearby.

    Valid by construction and checked: every building stays inside its lot, the path runs on
    street centre lines, and every straight segment (tracker start -> target start ->
    waypoints) keeps at least ``margin`` of horizontal clearance from every footprint
    (shapely). The tracker starts ``tracker_gap`` behind the target at its altitude, with
    V = speed_ratio V' >= V'.

    Parameters
    ----------
    seed : int
        Seed of the world; the same seed gives the same world.
    **opts
        Fields of :class:`WorldOptions`; unknown names raise UserError.

    Returns
    -------
    WorldConfig
        Named ``generated_<seed>``, with explicit buildings (no ``[generator]`` block) and
        enough steps for the target to fly its path.
    """
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise UserError(f"generate: seed: expected an integer >= 0, got {seed!r}")
    o = _options(opts)
    rng = np.random.default_rng(seed)
    n_x, n_y = o.blocks
    centres = block_centers(o.blocks, o.block_size, o.street_width)
    n = len(centres)
    square = rng.random(n) < o.square_probability
    if not square.any():
        square[rng.integers(n)] = True
    split = (rng.random(n) < o.split_probability) & ~square
    if not split.any():
        split[rng.choice(np.flatnonzero(~square))] = True
    lo, hi = o.height_range
    buildings = []
    blocks_iter = zip(centres, square, split, strict=True)
    for (cx, cy), is_square, is_split in _progress(blocks_iter, n, "generate"):
        if is_square:
            continue
        for lot in _lots(rng, o, float(cx), float(cy), bool(is_split)):
            c, s, yaw = _fit_in_lot(rng, lot, (0.6, 1.0), 20.0 if rng.random() < 0.25 else 0.0)
            h = round(float(lo * (hi / lo) ** rng.random()), 2)
            buildings.append(BuildingConfig(center=c, size=(s[0], s[1], h), yaw_deg=yaw))

    X, Y = street_lines(o.blocks, o.block_size, o.street_width)
    nodes = _walk(rng, o)
    xy = np.array([(X[i], Y[j]) for i, j in nodes])
    boxes = obstacle_boxes(buildings)
    polys = footprint_polygons(boxes)
    # Altitude cap per leg: 0.8 x the lowest roof lining it, so the target stays occludable.
    reach = 0.5 * (o.block_size + o.street_width)
    leg_cap = []
    for p, q in zip(xy[:-1], xy[1:], strict=True):
        d = shapely.distance(shapely.linestrings([p, q]), polys)
        near = boxes.height[d < reach]
        leg_cap.append(0.8 * near.min() if near.size else o.altitude_range[1])
    node_cap = [
        min(leg_cap[max(k - 1, 0)], leg_cap[min(k, len(leg_cap) - 1)]) for k in range(len(xy))
    ]
    z_lo, z_hi = o.altitude_range
    z = _round(rng.uniform(z_lo, np.clip(node_cap, z_lo, z_hi)))
    path = [(float(x), float(y), zz) for (x, y), zz in zip(xy, z, strict=True)]

    heading = (xy[1] - xy[0]) / np.linalg.norm(xy[1] - xy[0])
    tracker_xy = _round(xy[0] - o.tracker_gap * heading)
    tracker_start = (tracker_xy[0], tracker_xy[1], path[0][2])

    segments = np.array(
        [[tracker_start[:2], path[0][:2]]]
        + [[p[:2], q[:2]] for p, q in zip(path[:-1], path[1:], strict=True)]
    )
    clearance = segment_clearance(boxes, segments)
    if clearance.min() < o.margin:
        raise RuntimeError(
            f"generated path clearance {clearance.min():.2f} m < margin {o.margin} m (seed {seed})"
        )

    length = float(np.linalg.norm(np.diff(np.array(path), axis=0), axis=1).sum())
    V_prime = o.target_speed
    return WorldConfig(
        name=f"generated_{seed}",
        description=(
            f"Procedural city (seed {seed}): {n_x}x{n_y} blocks, {len(buildings)} buildings, "
            f"{int(square.sum())} open squares; the target flies {length:.0f} m along the streets "
            f"with {o.legs - 1} corners."
        ),
        dt=o.dt,
        steps=int(math.ceil(length / V_prime / o.dt)) + 20,
        buildings=tuple(buildings),
        tracker=TrackerConfig(start=tracker_start, max_speed=round(o.speed_ratio * V_prime, 6)),
        target=TargetConfig(start=path[0], max_speed=V_prime, waypoints=tuple(path[1:])),
    )
