"""Suite files (``suites/*.toml``): families of scenarios, and what each episode draws.

A suite is a set of **families**; each episode of a family is drawn by its own seed, derived
from the suite's base seed, the family's name and the episode's index (numpy SeedSequence), so
that adding episodes or families never changes the ones already drawn. Everything that makes
two episodes differ comes from that seed: the city, the target's route, the starts, the
speeds, the sensor noise, and (as the simulation seed) the laser's noise and the target's own
randomness. Keys::

    name, description, steps, episodes, seed, reference, dt, safety_margin
    [[family]]
    name, description, episodes, steps, exposure_slack, safety_margin
    worlds  = ["urban_blocks", "path/to/file.toml"]       # or:
    city    = { kind = "grid" | "jittered", blocks, block_size, street_width, height_range, fill }
            | { kind = "rooms", rooms, room_size, door_width, openness, loops }
    target  = { motion = "route" | "random" | "evasive" | "waypoints", corner_clearance, legs,
                speed_ratio, altitude }
    tracker = { max_speed, start_distance, odometry_sigma, odometry_drift }
    sensor  = { <any [sensor] field of a world file>, e.g. detector = "cluster" }
    detector = { <a world file's [detector] table>, e.g. follow_in_part = true,
                 tracks = { part_ratio = 3.0 } }
    planar  = { altitude, mobility = "point" | "diffdrive" }
    movers  = { count, size, speed, motion = "random" | "crossing" | [both],
                shape = "box" | "sphere" | [both], target_sized, altitude }

A value written ``[lo, hi]`` is drawn uniformly per episode (an integer key draws an integer
in lo..hi); a plain number is used as it is. ``height_range`` is the city's own [lo, hi]
range of building heights, not drawn. ``speed_ratio`` = V' / V, at most 1 (the thesis'
assumption is V' <= V). ``motion = "waypoints"`` keeps a world file's own waypoints (worlds
families only).

``tracker.odometry_sigma`` / ``odometry_drift`` are the drawn world's ``[tracker]`` own-pose
noise (m, white; m/s, random walk). ``movers`` draws a crowd of moving obstacles per episode
(:func:`aerial_vantage.world.crowds.crowd_movers`): ``count`` movers (an integer range),
each with its own ``motion`` and ``shape`` (one of those listed, uniformly), ``size`` (a box's
three extents or a sphere's diameter, each drawn from the range, m) and ``speed`` (m/s); the
first ``round(target_sized * count)`` are boxes of the target helicopter's extents
(:data:`~aerial_vantage.world.crowds.TARGET_SIZED`), look-alikes for the detector.
``altitude`` (default: the target's) is the altitude band of the random movers (on a planar
slice, the slice's). A speed above what the physics step resolves for the smallest mover
(:func:`aerial_vantage.world.movers.max_mover_speed`) is refused, as in a world file, not
clipped: a clipped draw would no longer be the family the file declares.

Draws that a family without a key would not make come from children of the episode's seed of
their own (the movers the third, the odometry the fourth), so adding ``movers`` or the
odometry keys to a family leaves its city, route, starts, speeds and sensor as they were.

This module holds the schema (:class:`SuiteConfig`, :class:`FamilyConfig`,
:class:`MoversFamily`, the keys and their bounds) and finds suite files
(:func:`bundled_suites`, :func:`resolve_suite`). Reading one is
:func:`~aerial_vantage.experiment.suite_parse.load_suite` (file -> validated
:class:`SuiteConfig`, or a WorldFileError naming the file and the dotted key); drawing a
family's k-th episode as a world is :func:`~aerial_vantage.experiment.suite_draw.draw_world`
(seeded by :func:`~aerial_vantage.experiment.suite_draw.episode_seed`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from aerial_vantage import bounds
from aerial_vantage.config import (
    MOVER_SHAPES,
)
from aerial_vantage.errors import UserError

_SUITES_DIR = Path(__file__).resolve().parent.parent / "data" / "suites"
"""Bundled suite files (a symlink to the repository's ``suites/`` in a source checkout,
package data in an installed wheel)."""

FAMILY_NAME_MAX = 40
"""Longest family name: an episode's world is named ``FAMILY-kkk`` (``FAMILY-WORLD-kkk`` in a
worlds family), within the world-name bound."""
MAX_FAMILY_EPISODES = 10_000
"""Most episodes of one family (every one is drawn and written as a world file)."""
_EPISODES = f"an integer in [1, {MAX_FAMILY_EPISODES}]"
_STEPS = f"an integer in [1, {bounds.MAX_STEPS}]"
MAX_FAMILY_MOVERS = 50
"""Most movers of one drawn episode (each is a body of the model and a ray-geom test per
line-of-sight check)."""
MAX_MOVER_SIZE = 5.0
"""Largest drawn mover extent (m): a mover much wider than a street could not cross one."""
SUITE_MOVER_MOTIONS = ("random", "crossing")
"""Motions of drawn movers (``"waypoints"`` needs a hand-placed path)."""
CITY_KINDS = ("grid", "jittered", "rooms")
SUITE_MOTIONS = ("route", "random", "evasive", "waypoints")
MOBILITIES = ("point", "diffdrive")

_TOP_KEYS = (
    "name",
    "description",
    "steps",
    "episodes",
    "seed",
    "reference",
    "dt",
    "safety_margin",
    "family",
)
_FAMILY_KEYS = (
    "name",
    "description",
    "episodes",
    "steps",
    "worlds",
    "city",
    "target",
    "tracker",
    "sensor",
    "detector",
    "planar",
    "movers",
    "exposure_slack",
    "safety_margin",
)
_STREET_KEYS = ("kind", "blocks", "block_size", "street_width", "height_range", "fill")
_ROOMS_KEYS = ("kind", "rooms", "room_size", "door_width", "openness", "loops")
_TARGET_KEYS = ("motion", "corner_clearance", "legs", "speed_ratio", "altitude")
_TRACKER_KEYS = ("max_speed", "start_distance", "odometry_sigma", "odometry_drift")
_MOVERS_KEYS = ("count", "size", "speed", "motion", "shape", "target_sized", "altitude")
_PLANAR_KEYS = ("altitude", "mobility")

Range = tuple[float, float]
"""A value drawn uniformly per episode from [lo, hi] (lo == hi: a fixed value)."""


@dataclass(frozen=True)
class MoversFamily:
    """A family's ``movers``: how each episode's crowd is drawn. Ranges are (lo, hi) pairs."""

    count: tuple[int, int]
    """Movers per episode."""
    size: Range = (0.5, 2.0)
    """Each extent of a box, or a sphere's diameter (m), drawn per mover."""
    speed: Range = (0.5, 2.0)
    """m/s, drawn per mover."""
    motions: tuple[str, ...] = SUITE_MOVER_MOTIONS
    """Each mover's motion, drawn among these."""
    shapes: tuple[str, ...] = MOVER_SHAPES
    """Each mover's shape (but the target-sized ones'), drawn among these."""
    target_sized: float = 0.0
    """Fraction of the movers that are boxes of the target's extents."""
    altitude: Range | None = None
    """Altitudes (m) of the random movers (None: the family's target altitudes)."""


@dataclass(frozen=True)
class FamilyConfig:
    """One family of a suite: how its episodes are drawn. Ranges are (lo, hi) pairs."""

    name: str
    episodes: int
    steps: int
    description: str = ""
    worlds: tuple[str, ...] = ()
    """World files / bundled names, each run at every episode seed (or a drawn city)."""
    city: dict[str, Any] = field(default_factory=dict)
    """The drawn city: ``kind`` and its ranges (empty with ``worlds``)."""
    motion: str | None = None
    """Target motion (None: a worlds family keeps each world's own)."""
    corner_clearance: Range = (2.0, 2.0)
    legs: tuple[int, int] = (5, 5)
    speed_ratio: Range | None = None
    """V' / V (None: a worlds family keeps each world's own speeds)."""
    altitude: Range = (3.0, 12.0)
    max_speed: Range = (3.0, 3.0)
    """Tracker speed bound V (m/s)."""
    start_distance: Range = (6.0, 6.0)
    odometry_sigma: Range | None = None
    """Own-pose white noise (m) of the drawn ``[tracker]`` (None: none drawn)."""
    odometry_drift: Range | None = None
    """Own-pose random-walk drift (m/s) of the drawn ``[tracker]`` (None: none drawn)."""
    movers: MoversFamily | None = None
    """The drawn crowd of moving obstacles (None: none)."""
    sensor: dict[str, Any] = field(default_factory=dict)
    """[sensor] overrides: field -> value or range."""
    detector: dict[str, Any] = field(default_factory=dict)
    """[detector] settings of every drawn world (as a world file's table, sub-tables as
    nested dicts; fixed values, not drawn), over a worlds family's own."""
    planar_altitude: float | None = None
    mobility: str = "point"
    exposure_slack: float | None = None
    """The common slack L (m) of the stealth metric for every tracker (a stealth family)."""
    safety_margin: float | None = None

    @property
    def planar(self) -> bool:
        """The family runs on the planar slice (the planar trackers)."""
        return self.planar_altitude is not None or self.city.get("kind") == "rooms"


@dataclass(frozen=True)
class SuiteConfig:
    """A validated suite file."""

    name: str
    families: tuple[FamilyConfig, ...]
    description: str = ""
    seed: int = 0
    reference: str = "servo"
    """The tracker every other one is compared with, episode by episode (its planar
    counterpart in planar families)."""
    dt: float = 0.1
    safety_margin: float | None = None
    source: str = "<memory>"

    def family(self, name: str) -> FamilyConfig:
        for f in self.families:
            if f.name == name:
                return f
        raise UserError(
            f"--families: no family {name!r} in suite {self.name!r}; expected one of "
            f"{', '.join(f.name for f in self.families)}"
        )


# --------------------------------------------------------------------------------------
# Finding and reading suite files
# --------------------------------------------------------------------------------------


def bundled_suites() -> dict[str, Path]:
    """The suite files shipped with the package, by name (file stem)."""
    return {p.stem: p for p in sorted(_SUITES_DIR.glob("*.toml"))}


def resolve_suite(name_or_path: str | Path) -> Path:
    """An existing file, else a bundled suite's name; a UserError lists the bundled ones."""
    path = Path(name_or_path)
    if path.is_file():
        return path
    suites = bundled_suites()
    if str(name_or_path) in suites:
        return suites[str(name_or_path)]
    raise UserError(
        f"suite {str(name_or_path)!r}: no such file or bundled suite; expected a path to a "
        f".toml file or one of {', '.join(suites) or '(none bundled)'}"
    )
