"""Limits on user input, each with its reason, in one place.

World files, suite files and command lines are checked against these before anything is
built or allocated, so that a value too large for this machine (a sensor of a billion rays,
a city of a million blocks, a seed range of a trillion episodes) is a one-line error naming
the key, the value and the allowed range, never a MemoryError, an OverflowError or a hang.

Names that become parts of file names (world and suite names) are checked by
:func:`name_problem` / :func:`check_name`; file names of a batch's outputs are built by
:func:`safe_stem` and kept inside their directory by :func:`inside`.

Main names: :class:`Bound`, :data:`WORLD_BOUNDS`, :data:`TRACKER_PARAM_BOUNDS`,
:func:`check_tracker_param`, :func:`sensor_rays`, :data:`MAX_SENSOR_RAYS`,
:func:`dt_problem`, :data:`PHYSICS_TIMESTEP`.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from aerial_vantage.errors import ParameterError, UserError

# --------------------------------------------------------------------------------------
# Names and output paths
# --------------------------------------------------------------------------------------

NAME_MAX = 64
"""Longest world or suite name (it becomes part of file names such as
``WORLD__TRACKER__SEED.rrd``, which most filesystems cap at 255 bytes)."""

_NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.-]*")
NAME_RULE = (
    f"a string of 1 to {NAME_MAX} characters: letters, digits, '_', '-' and '.', "
    "not starting with '.' or '-'"
)
"""What :func:`name_problem` accepts (ASCII, so that the name is a safe file name
everywhere: no path separator, no NUL, no '..')."""


def name_problem(value: Any) -> str | None:
    """Why ``value`` is not a valid world / suite name (see :data:`NAME_RULE`), or None."""
    if not isinstance(value, str):
        return f"expected {NAME_RULE}, got {_show(value)}"
    if len(value) > NAME_MAX or not _NAME.fullmatch(value):
        return f"expected {NAME_RULE}, got {_show(value)}"
    return None


def check_name(value: Any, label: str) -> str:
    """``value`` if it is a valid name, else a UserError ``"{label}: expected ..."``.

    ``label`` names where the name came from (``"suites/a.toml: name"``, ``"--name"``).
    """
    problem = name_problem(value)
    if problem is not None:
        raise UserError(f"{label}: {problem}")
    return value


_UNSAFE = re.compile(r"[^A-Za-z0-9_.-]")


def safe_stem(*parts: Any) -> str:
    """``part__part__part`` with every character outside ``[A-Za-z0-9_.-]`` replaced by
    ``_`` and no leading dot, so that the result is one plain file name (names are
    validated at load; this also holds for worlds built in code)."""
    stem = "__".join(_UNSAFE.sub("_", str(p)) for p in parts)
    return ("_" + stem[1:] if stem.startswith(".") else stem) or "_"


def inside(root: str | Path, path: str | Path) -> Path:
    """``path`` if it lies inside the directory ``root`` (after resolving ``..`` and
    symbolic links), else a UserError: no output of a batch is written outside ``--out``."""
    root_r, path_r = Path(root).resolve(), Path(path).resolve()
    if not path_r.is_relative_to(root_r):
        raise UserError(f"output path {str(path)!r} lies outside {str(root)!r}")
    return Path(path)


# --------------------------------------------------------------------------------------
# Numeric bounds
# --------------------------------------------------------------------------------------


def _show(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _fmt(x: float) -> str:
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    return f"{x:g}" if abs(x) < 1e6 or not float(x).is_integer() else f"{int(x):,}"


@dataclass(frozen=True)
class Bound:
    """An allowed range [lo, hi] (or open at either end) with a unit and its reason."""

    lo: float
    hi: float
    unit: str = ""
    reason: str = ""
    lo_open: bool = False
    hi_open: bool = False
    integer: bool = False
    """Only integers (bools excluded)."""

    def contains(self, value: Any) -> bool:
        if isinstance(value, bool) or not isinstance(value, int | float):
            return False
        try:
            v = float(value)
        except OverflowError:
            return False
        if math.isnan(v) or self.integer and not v.is_integer():
            return False
        above = v > self.lo if self.lo_open else v >= self.lo
        below = v < self.hi if self.hi_open else v <= self.hi
        return above and below

    def describe(self) -> str:
        """``"a positive number <= 1000 m"``, ``"a number in [1, 360] deg"`` (+ the
        reason)."""
        kind, a = ("integer", "an") if self.integer else ("number", "a")
        unit = f" {self.unit}" if self.unit else ""
        below = "<" if self.hi_open else "<="
        if self.lo == 0 and self.lo_open or self.integer and self.lo == 1 and not self.lo_open:
            text = f"a positive {kind} {below} {_fmt(self.hi)}{unit}"
        elif self.lo == 0:
            text = f"{a} {kind} >= 0 and {below} {_fmt(self.hi)}{unit}"
        else:
            left, right = "(" if self.lo_open else "[", ")" if self.hi_open else "]"
            text = f"{a} {kind} in {left}{_fmt(self.lo)}, {_fmt(self.hi)}{right}{unit}"
        return f"{text} ({self.reason})" if self.reason else text

    def problem(self, value: Any) -> str | None:
        """``"expected ..., got ..."`` if ``value`` is outside, else None."""
        return None if self.contains(value) else f"expected {self.describe()}, got {_show(value)}"

    def check(self, value: Any, label: str) -> Any:
        """``value``, or a UserError ``"{label}: expected ..., got ..."``."""
        problem = self.problem(value)
        if problem is not None:
            raise UserError(f"{label}: {problem}")
        return value


PHYSICS_TIMESTEP = 0.005
"""MuJoCo's physics step (s); the control period is a whole number of these."""

MAX_DT = 1.0
"""Longest control period (s)."""

MAX_STEPS = 1_000_000
MAX_SPEED = 100.0
MAX_SENSOR_RAYS = 2_000_000
"""Rays of one sweep (azimuth columns x elevation rows): each ray holds a few float64
arrays through sensing and perception, so 2 million rays is ~0.5 GB at peak."""
MAX_EXTENT = 10_000.0
"""Largest coordinate or size in a world file (m): a city, not a planet."""
MAX_BLOCKS = 316
"""Blocks along each side of a world file's ``[generator]`` city: 316 x 316 is 99,856
buildings, the largest city benchmarked (``aerial-vantage bench``)."""
MAX_GENERATE_BLOCKS = 150
"""Blocks along each side of ``aerial-vantage generate``: its blocks are cut into up to four
lots each, so 150 x 150 stays within :data:`MAX_BUILDINGS` (and takes about 8 s)."""
MAX_BUILDINGS = 100_000
"""Buildings and walls of one world (each is a MuJoCo geom; the largest city benchmarked
has 99,856)."""
MAX_SEED = 2**63 - 1
"""Seeds fit a signed 64-bit integer (results tables, numpy)."""
MAX_SEEDS = 100_000
"""Seeds of one batch (each is a row per world and tracker)."""
MAX_EPISODES = 1_000_000
"""Episodes of one batch (their plan is held in memory)."""
MAX_GENERATED = 10_000
"""Generated worlds of one batch (each is written to ``DIR/worlds/``)."""
MAX_JOBS = 256
"""Worker processes of a local batch."""
MAX_LEGS = 1_000
"""Legs of a generated target path."""

WORLD_BOUNDS: dict[str, Bound] = {
    "steps": Bound(
        1,
        MAX_STEPS,
        "steps",
        f"each step is a record held in memory; {MAX_STEPS:,} steps of 0.1 s are 28 h",
        integer=True,
    ),
    "generator.blocks": Bound(
        1,
        MAX_BLOCKS,
        "",
        f"per side; {MAX_BLOCKS} x {MAX_BLOCKS} is the largest city benchmarked",
        integer=True,
    ),
    "generator.block_size": Bound(0, 1000.0, "m", lo_open=True),
    "generator.street_width": Bound(0, 1000.0, "m", lo_open=True),
}
"""Bounds of world-file keys (dotted) not declared on a config field, read by
:mod:`aerial_vantage.world.table_reader`; the bounds of ``[sensor]``, ``[tracker]``,
``[target]`` and ``[planar]`` keys are declared on their fields in :mod:`aerial_vantage.config`
(its :class:`~aerial_vantage.config.Key`)."""


def dt_problem(dt: Any) -> str | None:
    """Why ``dt`` is not a usable control period, or None: between one physics step
    (:data:`PHYSICS_TIMESTEP`) and :data:`MAX_DT`, and a whole number of physics steps, so
    that the trackers are told the period the simulation really runs."""
    what = (
        f"a control period in [{PHYSICS_TIMESTEP:g}, {MAX_DT:g}] s that is a whole multiple "
        f"of the physics step {PHYSICS_TIMESTEP:g} s"
    )
    if isinstance(dt, bool) or not isinstance(dt, int | float):
        return f"expected {what}, got {_show(dt)}"
    try:
        x = float(dt)
    except OverflowError:
        return f"expected {what}, got {_show(dt)}"
    if not (PHYSICS_TIMESTEP * (1 - 1e-9) <= x <= MAX_DT):
        return f"expected {what}, got {_show(dt)}"
    n = x / PHYSICS_TIMESTEP
    if abs(n - round(n)) > 1e-6 * n:
        return f"expected {what}, got {_show(dt)}"
    return None


def sensor_rays(
    azimuth_resolution_deg: float,
    fov_deg: float,
    elevation_min_deg: float,
    elevation_max_deg: float,
    elevation_resolution_deg: float,
) -> float:
    """Rays of one sweep, computed in floats before anything is allocated (the same grid
    as :func:`~aerial_vantage.sensing.laser.ray_grid`; may be inf)."""
    span = elevation_max_deg - elevation_min_deg
    per_column = (360.0 if fov_deg >= 360.0 else fov_deg) / azimuth_resolution_deg
    per_row = span / elevation_resolution_deg
    if not (math.isfinite(per_column) and math.isfinite(per_row)):
        return math.inf  # a step so fine that the count overflows a float
    if fov_deg >= 360.0:
        columns = max(1.0, round(per_column))
    else:
        columns = math.floor(per_column + 1e-9) + 1
    rows = math.floor(per_row + 1e-9) + 1
    return float(columns) * float(rows)


# --------------------------------------------------------------------------------------
# Tracker parameters
# --------------------------------------------------------------------------------------

_ANY = math.inf
_M = "m"
_S = "s"
TRACKER_PARAM_BOUNDS: dict[str, Bound] = {
    "clearance": Bound(0, 100.0, _M, "a distance kept from obstacles"),
    "ground_clearance": Bound(0, 1000.0, _M, "a height kept above the ground"),
    "ceiling": Bound(0, _ANY, _M, "an altitude; inf = none", lo_open=True),
    "recovery_steps": Bound(0, MAX_STEPS, "steps", integer=True),
    "search_time": Bound(0, 3600.0, _S, "a search time"),
    "sigma": Bound(0, 100.0, "", "a spread", lo_open=True),
    "delta": Bound(0, 100.0, _M),
    "lateral_zone": Bound(0, 1000.0, _M),
    "lateral_margin": Bound(0, 1000.0, _M),
    "eta": Bound(0, 100.0, "", lo_open=True),
    "horizon": Bound(0, 3600.0, _S, "a time ahead", lo_open=True),
    "range_horizon": Bound(0, 3600.0, _S, "a time ahead", lo_open=True),
    "standoff": Bound(0, 1000.0, _M, "a distance to the target"),
    "fov_horizon": Bound(0, 3600.0, _S, "a time ahead", lo_open=True),
    "newton_steps": Bound(0, 1000, "", integer=True),
    "newton_min_prob": Bound(0, 1.0, "", "a probability"),
    "match_radius": Bound(0, 1000.0, _M, lo_open=True),
    "time_cap": Bound(0, 1e6, _S, lo_open=True),
    "yaw_gain": Bound(0, 100.0, "1/s"),
    "gain": Bound(0, 1e4, "", "a feedback gain"),
    "max_yaw_rate": Bound(0, 100.0, "rad/s", lo_open=True),
    "fov_margin": Bound(0, math.pi, "rad", "an angle"),
    "fov_centring": Bound(0, 100.0, ""),
    "arrive_tolerance": Bound(0, 1000.0, _M, lo_open=True),
    "escape_horizon": Bound(0, 3600.0, _S, "a time ahead", lo_open=True),
    "velocity_window": Bound(1, 10_000, "steps", integer=True),
    "position_sigma": Bound(0, 100.0, _M, "a standard deviation"),
    "lookout": Bound(0, 1000.0, _M, "a distance; 0 = V x lookout_time"),
    "lookout_time": Bound(0, 3600.0, _S),
    "margin_fraction": Bound(0, 1.0, "", "a fraction"),
    "min_range": Bound(0, 1000.0, _M),
    "min_sde": Bound(0, 1e6, ""),
}
"""Bounds of the built-in trackers' numeric parameters, by name (a parameter means the same
thing in every tracker that has it). Parameters not listed here only have to be finite."""


def check_tracker_param(tracker: str, key: str, value: Any) -> None:
    """A UserError naming the tracker and the parameter if a number is outside its bound
    (:data:`TRACKER_PARAM_BOUNDS`) or, for parameters without one, not finite."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return
    bound = TRACKER_PARAM_BOUNDS.get(key)
    if bound is None:
        try:
            finite = math.isfinite(value)
        except OverflowError:  # an int too large for a float
            finite = False
        if not finite:
            raise ParameterError(
                key,
                f"tracker {tracker!r}: parameter {key!r}: expected a finite number, "
                f"got {_show(value)}",
            )
        return
    problem = bound.problem(value)
    if problem is not None:
        raise ParameterError(key, f"tracker {tracker!r}: parameter {key!r}: {problem}")
