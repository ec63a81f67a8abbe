"""Headless batches: the cross product worlds x trackers x seeds, run in worker processes.

Each finished episode becomes one row of ``DIR/results.csv`` at once (written, flushed and
fsynced by the parent process), so a batch that dies keeps everything finished so far, and
rerunning the same command resumes: episodes whose (world, tracker, seed) already has a row
are skipped. An episode that raises is recorded with status ``error`` and its message; the
others go on. At the end the batch is summarised per world x tracker
(:mod:`~aerial_vantage.experiment.summary`) into ``DIR/summary.md`` and PNG plots.

With ``--record lost|failed|all`` each episode is recorded to rerun as it runs and the
recording is kept as ``DIR/recordings/WORLD__TRACKER__SEED.rrd`` if the target was out of view
at some step or the episode failed (a failed one up to the error), if it failed, or always.

Worlds come from files / bundled names, or are generated (``--generate N --generator-seed S``:
world k is :func:`~aerial_vantage.world.generator.generate_world` of :func:`derived_seed`
(S, k), named ``gen<S>_<kkkk>``, and written to ``DIR/worlds/`` so that a run can be
repeated and shared).

Main names: :class:`Episode` (one job), :func:`run_job` (what a worker runs),
:class:`ResultsFile` (the append-only CSV), :func:`plan_batch`, :func:`run_batch`,
:func:`register` / :func:`register_generate` (the ``batch`` and ``generate`` sub-commands).
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import dataclasses
import hashlib
import importlib
import json
import math
import os
import socket
import sys
import traceback
import zlib
from collections import defaultdict
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from time import perf_counter, process_time
from typing import Any

import numpy as np

try:
    import fcntl
except ImportError:  # not POSIX: batches on one --out are not locked against each other
    fcntl = None  # type: ignore[assignment]

from aerial_vantage import bounds
from aerial_vantage.argtypes import int_in, probe_directory, seed_arg, steps_arg
from aerial_vantage.config import WorldConfig, load_world, world_to_toml
from aerial_vantage.errors import ParameterError, UserError
from aerial_vantage.experiment.layout import (
    ERRORS_DIR_NAME,
    LOCK_NAME,
    RECORDINGS_DIR_NAME,
    RESULTS_NAME,
    SUMMARY_NAME,
    WORLDS_DIR_NAME,
    episode_stem,
)
from aerial_vantage.experiment.parameters import (
    TrackerVariant,
    check_world_params,
    episode_params,
    parse_param_args,
    parse_perception_args,
    parse_sweeps,
    tracker_variants,
    with_perception,
)

RECORD_MODES = ("lost", "failed", "all")
"""``--record``: keep the recordings of the episodes in which the target was out of view at
some step or that failed; of those that failed; of every episode."""

STATUS_OK = "ok"
STATUS_ERROR = "error"
STATUS_TIMEOUT = "timeout"
"""An episode stopped by ``--episode-timeout`` (its worker was killed and replaced)."""

KEY_COLUMNS = ("world", "tracker", "seed")
"""An episode's identity in the results (resume skips keys that have a row)."""
SETTING_COLUMNS = (
    "requested_steps",
    "dynamics",
    "world_hash",
    "family",
    "mobility",
    "tracker_params",
    "exposure_slack_setting",
)
"""What must match for a resumed row to count as the same episode: the run settings, and for
a suite's episodes their family, the base's mobility, the tracker's parameters beyond the
world's and the common slack of the stealth metric (empty in a plain batch)."""
RUN_COLUMNS = (
    "status",
    "error",
    "wall_s",
    "cpu_s",
    "host",
    "mujoco_warnings",
    "trajectory_digest",
)
"""How the run went: status ``ok`` / ``error`` / ``timeout``, the error message, wall and CPU
time (s) of the episode in its worker (CPU well below wall means the machine was busy with
other work), the worker (``host:pid``), MuJoCo warnings, and a digest of both helicopters'
trajectories (two episodes with the same digest flew the same, to the bit)."""

DYNAMICS = ("dynamic", "point")


def metric_columns() -> tuple[str, ...]:
    """The episode metric names, in :func:`~aerial_vantage.experiment.metrics.episode_metrics`
    order (read from the function itself, so new metrics become new columns)."""
    from aerial_vantage.experiment.metrics import episode_metrics

    return tuple(episode_metrics([]))


def result_columns() -> tuple[str, ...]:
    """All columns of ``results.csv``."""
    return KEY_COLUMNS + SETTING_COLUMNS + RUN_COLUMNS + metric_columns()


def is_timing_column(name: str) -> bool:
    """Columns that measure this machine (wall times, worker names, and the row check that
    covers them), not the episode: they differ between runs of the same seed and are left
    out when results are compared."""
    return name in ("wall_s", "cpu_s", "host", CHECK_COLUMN) or "_ms" in name


# --------------------------------------------------------------------------------------
# Episodes and the worker function
# --------------------------------------------------------------------------------------


def world_hash(world: WorldConfig) -> str:
    """A short digest of a world's content (its world-file text), so that a resumed batch
    notices a world file that changed under the same name."""
    try:
        text = world_to_toml(world)
    except ValueError:
        # A world with parameters world_to_toml cannot write: its repr is still exact.
        text = repr(dataclasses.replace(world, source=""))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]


@dataclass(frozen=True)
class Episode:
    """One job of a batch: a world, a tracker and a seed, with the run settings."""

    world: WorldConfig
    tracker: str
    """Registered tracker name (or one of ``extra_trackers``)."""
    seed: int
    steps: int
    """Control steps."""
    dynamics: str = "dynamic"
    """``"dynamic"`` or ``"point"``."""
    world_hash: str = ""
    """:func:`world_hash` of ``world``."""
    extra_trackers: tuple[tuple[str, str], ...] = ()
    """(name, ``"module:Class"``) trackers to register in the worker before running."""
    record: str = ""
    """One of :data:`RECORD_MODES`, or ``""``: no recording. Recording changes no result,
    so it is not one of the :meth:`settings` a resumed row must match."""
    record_detail: str = "low"
    """``--record-detail`` of the recording."""
    record_dir: str = ""
    """Directory of the kept recordings (``DIR/recordings``, set by :func:`run_batch`)."""
    family: str = ""
    """The suite family the episode was drawn from (``""`` in a plain batch)."""
    mobility: str = "point"
    """``--mobility`` of the tracker's base (``"point"`` or ``"diffdrive"``)."""
    tracker_params: tuple[tuple[str, Any], ...] = ()
    """Planner parameters on top of the world's ``[tracker]`` ones, as sorted pairs."""
    exposure_slack: float | None = None
    """The common slack (m) of the ``exposed`` metric for every tracker (None: each
    tracker's own, see :func:`~aerial_vantage.experiment.episode.exposure_slack`)."""
    base_tracker: str = ""
    """The registered tracker of a variant (``""``: ``tracker`` itself; a variant's
    ``tracker`` is its label, e.g. ``vantage[newton_steps=1]``)."""

    @property
    def key(self) -> tuple[str, str, int]:
        """(world name, tracker, seed)."""
        return (self.world.name, self.tracker, int(self.seed))

    def settings(self) -> dict[str, Any]:
        """The :data:`SETTING_COLUMNS` of this episode."""
        return {
            "requested_steps": self.steps,
            "dynamics": self.dynamics,
            "world_hash": self.world_hash,
            "family": self.family,
            "mobility": self.mobility,
            "tracker_params": json.dumps(dict(self.tracker_params), sort_keys=True)
            if self.tracker_params
            else "",
            "exposure_slack_setting": self.exposure_slack,
        }

    def label(self) -> str:
        return f"{self.world.name}/{self.tracker}/seed {self.seed}"

    def recording_path(self) -> Path:
        """Where its recording is kept."""
        return Path(self.record_dir) / f"{episode_stem(*self.key)}.rrd"


ERROR_CHARS = 300
"""Longest error message kept in ``results.csv`` (the whole traceback goes to ``errors/``)."""


def _one_line(err: BaseException) -> str:
    text = " ".join(str(err).split())
    line = f"{type(err).__name__}: {text}" if text else type(err).__name__
    return line if len(line) <= ERROR_CHARS else line[: ERROR_CHARS - 3] + "..."


def run_job(episode: Episode) -> dict[str, Any]:
    """Run one episode (in a worker process) and return its results row.

    Never raises for a failing episode: the row then has status ``error``, the one-line
    message in ``error`` and the traceback under the extra key ``traceback``.
    """
    row: dict[str, Any] = {
        "world": episode.world.name,
        "tracker": episode.tracker,
        "seed": int(episode.seed),
        **episode.settings(),
        "host": f"{socket.gethostname()}:{os.getpid()}",
    }
    from aerial_vantage.experiment.executors import announce

    with announce(episode.key):
        return _run_job(episode, row)


def _run_job(episode: Episode, row: dict[str, Any]) -> dict[str, Any]:
    t0, c0 = perf_counter(), process_time()
    recorder = None
    try:
        from aerial_vantage.experiment.episode import run_episode
        from aerial_vantage.tracking.registry import TRACKERS

        TRACKERS.update(dict(episode.extra_trackers))
        observers = []
        if episode.record:
            from aerial_vantage.recording import RerunRecorder

            part = _partial_recording(episode)
            part.parent.mkdir(parents=True, exist_ok=True)
            recorder = RerunRecorder(part, detail=episode.record_detail)
            observers.append(recorder)
        t0, c0 = perf_counter(), process_time()
        result = run_episode(
            episode.world,
            episode.base_tracker or episode.tracker,
            steps=episode.steps,
            seed=int(episode.seed),
            dynamics=episode.dynamics,
            mobility=episode.mobility,
            tracker_params=dict(episode.tracker_params),
            observers=observers,
            exposure_slack=episode.exposure_slack,
        )
    except Exception as err:  # noqa: BLE001 - one failing episode must not stop the batch
        row.update(
            status=STATUS_ERROR,
            error=_one_line(err),
            wall_s=perf_counter() - t0,
            cpu_s=process_time() - c0,
            traceback=traceback.format_exc(),
        )
        _keep_or_drop(episode, recorder, row)
        return row
    row.update(
        status=STATUS_OK,
        error="",
        wall_s=perf_counter() - t0,
        cpu_s=process_time() - c0,
        mujoco_warnings="; ".join(result.warnings),
        trajectory_digest=trajectory_digest(result),
        **result.metrics,
    )
    _keep_or_drop(episode, recorder, row)
    return row


def trajectory_digest(result: Any) -> str:
    """A short SHA-256 of both helicopters' positions at every step of an episode."""
    positions = np.ascontiguousarray(
        np.concatenate([result.array("tracker_pos"), result.array("target_pos")], axis=-1),
        dtype=np.float64,
    )
    return hashlib.sha256(positions.tobytes()).hexdigest()[:16]


def _partial_recording(episode: Episode) -> Path:
    """Where the recording is written while the episode runs."""
    return episode.recording_path().with_suffix(".rrd.part")


def wants_recording(mode: str, row: dict[str, Any]) -> bool:
    """Whether ``--record mode`` keeps the recording of the episode of ``row``."""
    if mode not in RECORD_MODES:
        return False
    if mode == "all" or row["status"] != STATUS_OK:
        return True
    return mode == "lost" and row["visible_steps"] < row["steps"]


def _keep_or_drop(episode: Episode, recorder: Any, row: dict[str, Any]) -> None:
    """Close the episode's recording (a failed one holds the steps up to the error) and
    keep it under its final name if :func:`wants_recording`, else delete it; the kept
    path goes to the row's extra key ``recording``."""
    if recorder is None:
        return
    recorder.close()
    part = _partial_recording(episode)
    if wants_recording(episode.record, row):
        os.replace(part, episode.recording_path())
        row["recording"] = str(episode.recording_path())
    else:
        part.unlink(missing_ok=True)


# --------------------------------------------------------------------------------------
# The results file
# --------------------------------------------------------------------------------------


def _cell(value: Any) -> str:
    """A CSV cell: lists as JSON, None as empty, floats exactly (repr)."""
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, list | tuple | dict):
        return json.dumps(value)
    if isinstance(value, float | np.floating):
        return repr(float(value))
    # One row is one line of the file (ResultsFile reads it line by line).
    return " ".join(str(value).splitlines())


def parse_cell(text: str) -> Any:
    """Inverse of :func:`_cell` for one cell: "" -> None, JSON lists, ints, floats, text."""
    if text == "":
        return None
    if text[0] in "[{":
        try:
            return json.loads(text)
        except json.JSONDecodeError:
            return text
    if text in ("true", "false"):
        return text == "true"
    for cast in (int, float):
        try:
            return cast(text)
        except ValueError:
            pass
    return text


CHECK_COLUMN = "row_check"
"""The last column of ``results.csv``: :func:`row_check` of the row's other cells, so that a
row cut short (even inside a number, with its newline kept) or edited is recognised."""


def row_check(cells: Sequence[str]) -> str:
    """CRC-32 (8 hex digits) of a row's cells as written, over whatever columns there are."""
    return f"{zlib.crc32(chr(31).join(cells).encode('utf-8')):08x}"


class ResultsFile:
    """``results.csv``: one row per finished episode, appended and fsynced one at a time.

    Every row ends with :data:`CHECK_COLUMN`. Opening the file reads the rows already there
    and checks the header (``columns`` + the check column). A last row cut short by a crash
    (no newline, or a cell cut inside with the newline kept: it fails its check) is dropped
    from the file with a notice on stderr, so that its episode runs again. Any other damage
    (bytes that are not UTF-8, a row that fails its check before the last, a bad key cell,
    a path that is not a readable file) is a UserError naming the file and the line: the
    file is never overwritten.

    Parameters
    ----------
    path : Path
        The CSV file (created with its header if missing or empty).
    columns : sequence of str
        The data columns (the check column is added after them).
    """

    def __init__(self, path: Path, columns: Sequence[str]) -> None:
        self.path = Path(path)
        self.columns = tuple(columns)
        self.header = (*self.columns, CHECK_COLUMN)
        self.rows: list[dict[str, Any]] = []
        self.dropped: list[int] = []
        """Line numbers of cut rows dropped on opening."""
        try:
            if self.path.is_dir():
                raise UserError(f"{self.path}: is a directory, expected the results file")
            if self.path.exists() and self.path.stat().st_size > 0:
                self._read_existing()
            else:
                with self.path.open("w", newline="", encoding="utf-8") as fh:
                    csv.writer(fh).writerow(self.header)
                    fh.flush()
                    os.fsync(fh.fileno())
        except OSError as err:
            raise UserError(
                f"{self.path}: cannot use the results file ({err.strerror or err})"
            ) from None

    def _damaged(self, line: int, what: str) -> UserError:
        return UserError(
            f"{self.path}: line {line}: {what}; the file is damaged or was edited: repair or "
            "delete that line, or use another --out"
        )

    def _read_existing(self) -> None:
        raw = self.path.read_bytes()
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError as err:
            raise self._damaged(raw[: err.start].count(b"\n") + 1, "not UTF-8 text") from None
        lines = text.split("\n")  # a row is one line: _cell keeps newlines out of cells
        if lines[-1] == "":
            lines.pop()
            cut = None
        else:
            cut = len(lines)  # killed in the middle of the last row: no newline
        header = tuple(next(csv.reader([lines[0]]), ()))
        if header != self.header:
            raise UserError(
                f"{self.path}: expected the results columns of this version "
                f"({', '.join(self.header[:4])}, ... {CHECK_COLUMN}), got "
                f"{', '.join(header[:4]) or 'an empty header'}; use another --out directory"
            )
        for number, line in enumerate(lines[1:], start=2):
            cells = next(csv.reader([line]), [])
            intact = len(cells) == len(self.header) and cells[-1] == row_check(cells[:-1])
            if number == len(lines) and (cut is not None or not intact):
                cut = number
                break
            if not intact:
                raise self._damaged(number, f"the row fails its {CHECK_COLUMN}")
            row = {k: parse_cell(v) for k, v in zip(self.columns, cells, strict=False)}
            if "seed" in row and not (isinstance(row["seed"], int) and row["seed"] >= 0):
                raise self._damaged(number, f"seed {cells[self.columns.index('seed')]!r}")
            self.rows.append(row)
        if cut is not None:
            keep = "".join(f"{line}\n" for line in lines[: cut - 1]).encode("utf-8")
            with self.path.open("r+b") as fh:
                fh.truncate(len(keep))
            self.dropped.append(cut)
            print(
                f"aerial-vantage: {self.path}: line {cut} was cut short (a batch stopped while "
                "writing it); dropped, its episode runs again",
                file=sys.stderr,
            )

    def latest(self) -> dict[tuple[str, str, int], dict[str, Any]]:
        """The last row of each (world, tracker, seed)."""
        out = {}
        for row in self.rows:
            out[(str(row["world"]), str(row["tracker"]), int(row["seed"]))] = row
        return out

    def append(self, row: dict[str, Any]) -> None:
        """Write one row and make it durable before returning (flush + fsync)."""
        cells = [_cell(row.get(c)) for c in self.columns]
        with self.path.open("a", newline="", encoding="utf-8") as fh:
            csv.writer(fh).writerow([*cells, row_check(cells)])
            fh.flush()
            os.fsync(fh.fileno())
        self.rows.append({c: parse_cell(v) for c, v in zip(self.columns, cells, strict=True)})


# --------------------------------------------------------------------------------------
# Planning: arguments -> worlds -> episodes (every check before any work starts)
# --------------------------------------------------------------------------------------


def parse_seeds(text: str) -> list[int]:
    """``"0:20"`` -> 0..19 (stop exclusive, as a Python range), ``"7"`` -> [7],
    ``"1,4,9"`` -> [1, 4, 9].

    Raises
    ------
    UserError
        Anything else, a negative seed, or an empty range such as ``"5:2"``.
    """
    expected = "START:STOP (stop exclusive, STOP > START >= 0), a seed, or a list a,b,c"
    s = text.strip()
    limit = (
        f"expected at most {bounds.MAX_SEEDS:,} seeds, each at most {bounds.MAX_SEED}, got {text!r}"
    )
    try:
        if ":" in s:
            start_text, _, stop_text = s.partition(":")
            start, stop = int(start_text), int(stop_text)
            if start < 0 or stop <= start:
                raise ValueError
            if stop - start > bounds.MAX_SEEDS or stop - 1 > bounds.MAX_SEED:
                raise UserError(f"--seeds: {limit}")
            seeds = list(range(start, stop))
        else:
            parts = s.split(",")
            if len(parts) > bounds.MAX_SEEDS:
                raise UserError(f"--seeds: {limit}")
            seeds = [int(v) for v in parts]
            if any(v < 0 for v in seeds) or len(set(seeds)) != len(seeds):
                raise ValueError
            if any(v > bounds.MAX_SEED for v in seeds):
                raise UserError(f"--seeds: {limit}")
    except ValueError:
        raise UserError(f"--seeds: expected {expected}, got {text!r}") from None
    return seeds


def parse_tracker_classes(items: Sequence[str] | None) -> dict[str, str]:
    """``["mine=my_pkg.trackers:MyTracker"]`` -> ``{"mine": "my_pkg.trackers:MyTracker"}``,
    each checked by importing it (so a typo fails before any work)."""
    out: dict[str, str] = {}
    for item in items or []:
        name, sep, target = item.partition("=")
        module, colon, cls_name = target.partition(":")
        if not sep or not name or not colon or not module or not cls_name:
            raise UserError(f"--tracker-class: expected NAME=MODULE:CLASS, got {item!r}")
        try:
            cls = getattr(importlib.import_module(module), cls_name)
        except (ImportError, AttributeError) as err:
            raise UserError(
                f"--tracker-class {item}: cannot import it ({_one_line(err)})"
            ) from None
        if not hasattr(cls, "from_params"):
            raise UserError(
                f"--tracker-class {item}: expected a class with from_params(context, params)"
            )
        out[name] = target
    return out


def parse_trackers(text: str, extra: dict[str, str]) -> list[str]:
    """``"vantage,servo"`` -> names, each registered, installed (entry points) or in
    ``extra``."""
    from aerial_vantage.tracking.registry import available_trackers

    names = [t.strip() for t in text.split(",") if t.strip()]
    known = sorted(set(available_trackers()) | set(extra))
    if not names:
        raise UserError(f"--trackers: expected a comma-separated list of {', '.join(known)}")
    for name in names:
        if name not in known:
            raise UserError(
                f"--trackers: unknown tracker {name!r}; expected one of {', '.join(known)}"
            )
    if len(set(names)) != len(names):
        raise UserError(f"--trackers: a tracker is listed twice in {text!r}")
    return names


def derived_seed(generator_seed: int, k: int) -> int:
    """The seed of generated world ``k``: an independent stream per world, derived from the
    generator seed (numpy SeedSequence), so adding worlds never changes the earlier ones."""
    return int(np.random.SeedSequence([int(generator_seed), int(k)]).generate_state(1)[0])


def generated_name(generator_seed: int, k: int) -> str:
    """``gen7_0012``."""
    return f"gen{int(generator_seed)}_{int(k):04d}"


def generated_worlds(count: int, generator_seed: int) -> list[WorldConfig]:
    """``count`` generated worlds named :func:`generated_name` (see :func:`derived_seed`)."""
    from aerial_vantage.world.generator import generate_world

    worlds = []
    for k in range(count):
        seed = derived_seed(generator_seed, k)
        world = generate_world(seed)
        worlds.append(
            dataclasses.replace(
                world,
                name=generated_name(generator_seed, k),
                description=f"{world.description} (world {k} of generator seed {generator_seed})",
            )
        )
    return worlds


def check_trackers_build(
    worlds: Sequence[WorldConfig],
    trackers: Sequence[str | TrackerVariant],
    extra: dict[str, str],
) -> None:
    """Build each tracker (variant) once per world, so that unknown planner parameters (a
    world's ``[tracker]`` tables, ``--param``, ``--sweep``) are a UserError now rather than
    an error in every episode."""
    from aerial_vantage.experiment.episode import tracker_context
    from aerial_vantage.tracking.registry import TRACKERS, make_tracker

    variants = [TrackerVariant(t) if isinstance(t, str) else t for t in trackers]
    saved = dict(TRACKERS)
    TRACKERS.update(extra)
    try:
        for world in worlds:
            check_world_params(world, sorted({v.tracker for v in variants}))
            for v in variants:
                params = episode_params(world, v.tracker, v.params_dict())
                try:
                    make_tracker(v.tracker, tracker_context(world, world.sensor), params)
                except ParameterError as err:
                    own = world.tracker.tracker_params.get(v.tracker, {})
                    table = f"tracker.params.{v.tracker}" if err.key in own else "tracker"
                    where = (
                        f"--param {v.tracker}.{err.key}"
                        if err.key in v.params_dict()
                        else f"{world.source}: {table}.{err.key}"
                    )
                    raise UserError(f"{where}: {err}") from None
                except UserError as err:
                    raise UserError(f"{world.source}: {err}") from None
                except Exception:  # noqa: BLE001, S110 - reported per episode when it runs
                    pass
    finally:
        TRACKERS.clear()
        TRACKERS.update(saved)


@dataclass(frozen=True)
class BatchPlan:
    """Everything a batch will run, checked."""

    episodes: tuple[Episode, ...]
    worlds: tuple[WorldConfig, ...]
    trackers: tuple[str, ...]
    seeds: tuple[int, ...]
    generated: tuple[WorldConfig, ...] = ()
    """The generated worlds (written to ``DIR/worlds/``)."""
    variants: tuple[TrackerVariant, ...] = ()
    """The trackers with their ``--param`` / ``--sweep`` values (``trackers`` are their
    labels)."""


def plan_batch(
    world_args: Sequence[str],
    trackers: Sequence[str],
    seeds: Sequence[int],
    *,
    steps: int | None = None,
    dynamics: str = "dynamic",
    generate: int = 0,
    generator_seed: int = 0,
    extra_trackers: dict[str, str] | None = None,
    check_trackers: bool = True,
    record: str = "",
    record_detail: str = "low",
    variants: Sequence[TrackerVariant] | None = None,
    perception: dict[str, Any] | None = None,
) -> BatchPlan:
    """Load / generate the worlds and list the episodes, seed-major (every world and tracker
    of seed 0, then of seed 1, ...), so that a batch stopped early covers all of them.

    Raises
    ------
    UserError
        No world, a world that cannot be loaded, two worlds of the same name, a tracker that
        rejects a world's planner parameters, bad counts, an unknown record mode or detail.
    """
    if record not in ("", *RECORD_MODES):
        raise UserError(f"--record: expected one of {', '.join(RECORD_MODES)}, got {record!r}")
    if record:
        from aerial_vantage.recording.rerun_sink import DETAILS

        if record_detail not in DETAILS:
            raise UserError(
                f"--record-detail: expected one of {', '.join(DETAILS)}, got {record_detail!r}"
            )
    if dynamics not in DYNAMICS:
        raise UserError(f"--dynamics: expected one of {', '.join(DYNAMICS)}, got {dynamics!r}")
    if not 0 <= generate <= bounds.MAX_GENERATED:
        raise UserError(
            f"--generate: expected an integer in [0, {bounds.MAX_GENERATED:,}], got {generate}"
        )
    n_worlds = len(world_args) + generate
    if n_worlds * len(trackers) * len(seeds) > bounds.MAX_EPISODES:
        raise UserError(
            f"batch: expected at most {bounds.MAX_EPISODES:,} episodes, got {n_worlds:,} "
            f"world(s) x {len(trackers)} tracker(s) x {len(seeds):,} seed(s)"
        )
    worlds = [load_world(a) for a in world_args]
    generated = generated_worlds(generate, generator_seed) if generate else []
    worlds += generated
    worlds = [with_perception(w, perception) for w in worlds]
    if not worlds:
        raise UserError("batch: expected at least one WORLD or --generate N")
    names = [w.name for w in worlds]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise UserError(f"batch: two worlds are named {twice[0]!r}; world names must be unique")
    extra = dict(extra_trackers or {})
    if variants is None:
        variants = [TrackerVariant(t) for t in trackers]
    labels = [v.label for v in variants]
    if len(set(labels)) != len(labels):
        raise UserError(f"batch: a tracker variant is listed twice in {', '.join(labels)}")
    if check_trackers:
        check_trackers_build(worlds, variants, extra)
    hashes = {w.name: world_hash(w) for w in worlds}
    extra_items = tuple(sorted(extra.items()))
    episodes = tuple(
        Episode(
            w,
            v.label,
            int(s),
            int(w.steps if steps is None else steps),
            dynamics,
            hashes[w.name],
            extra_items,
            record,
            record_detail,
            tracker_params=v.params,
            base_tracker=v.tracker if v.params else "",
        )
        for s in seeds
        for w in worlds
        for v in variants
    )
    return BatchPlan(
        episodes,
        tuple(worlds),
        tuple(labels),
        tuple(int(s) for s in seeds),
        tuple(generated),
        tuple(variants),
    )


# --------------------------------------------------------------------------------------
# Running
# --------------------------------------------------------------------------------------


@dataclass
class BatchReport:
    """What a batch did."""

    total: int
    """Episodes in the batch."""
    skipped: int
    """Already in the results (resumed)."""
    ran: int = 0
    ok: int = 0
    failed: int = 0
    """Episodes of this run that raised."""
    recorded: int = 0
    """Recordings this run kept (``--record``)."""
    elapsed_s: float = 0.0
    rows: list[dict[str, Any]] = field(default_factory=list)
    """The latest row of every episode of the batch that has one (this run's and earlier)."""

    @property
    def errors(self) -> int:
        """Episodes of the batch whose latest row is an error."""
        return sum(1 for r in self.rows if r["status"] != STATUS_OK)


def open_results(plan: BatchPlan, out: Path) -> ResultsFile:
    """Open (or create) ``out/results.csv`` and check that every episode of ``plan`` already
    there was run with the same steps, dynamics and world content.

    Raises
    ------
    UserError
        A different header, or an episode recorded with other settings.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    results = ResultsFile(out / RESULTS_NAME, result_columns())
    _check_resume(plan, results.latest())
    return results


def _check_resume(plan: BatchPlan, done: dict[tuple[str, str, int], dict[str, Any]]) -> None:
    for ep in plan.episodes:
        row = done.get(ep.key)
        if row is None:
            continue
        for key, value in ep.settings().items():
            if _cell(row.get(key)) != _cell(value):
                raise UserError(
                    f"results already hold {ep.label()} with {key} = {row[key]} (now {value}); "
                    "rerun with the same settings to resume, or use another --out"
                )


LOST_BEFORE_ALONE = 2
"""Times an episode may be lost with a broken worker pool before it is run on its own."""
WORKER_DIED = "WorkerDied: the worker process died while running this episode (a native crash?)"


def _failed_row(ep: Episode, error: str) -> dict[str, Any]:
    """The results row of an episode that produced no row of its own."""
    return {
        **dict(zip(KEY_COLUMNS, ep.key, strict=True)),
        **ep.settings(),
        "status": STATUS_ERROR,
        "error": error,
    }


def _timeout_row(ep: Episode, timeout: float | None) -> dict[str, Any]:
    """The results row of an episode stopped by ``--episode-timeout``."""
    return {
        **_failed_row(ep, f"Timeout: the episode ran longer than --episode-timeout {timeout} s"),
        "status": STATUS_TIMEOUT,
    }


_LOCKS: dict[Path, list[Any]] = {}
"""Locks this process holds: resolved directory -> [open lock file, depth]."""


@contextlib.contextmanager
def batch_lock(out: Path) -> Iterator[None]:
    """Hold ``out/.batch.lock`` (an exclusive ``flock``, released by the system when this
    process ends, however it ends) while a batch runs, so that a second batch on the same
    directory refuses instead of running everything again. Re-entrant in one process.

    Raises
    ------
    UserError
        Another process holds the lock.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    key = out.resolve()
    if key in _LOCKS:
        _LOCKS[key][1] += 1
        try:
            yield
        finally:
            _LOCKS[key][1] -= 1
        return
    fh = (key / LOCK_NAME).open("a+", encoding="utf-8")
    try:
        if fcntl is not None:
            fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        fh.seek(0)
        holder = fh.read().strip() or "?"
        fh.close()
        raise UserError(
            f"--out {str(out)!r}: another batch (process {holder}) is running in this "
            "directory; wait for it to finish, or use another --out"
        ) from None
    fh.seek(0)
    fh.truncate()
    fh.write(f"{os.getpid()}\n")
    fh.flush()
    _LOCKS[key] = [fh, 1]
    try:
        yield
    finally:
        del _LOCKS[key]
        fh.close()  # releases the flock


def _error_log(out: Path, row: dict[str, Any]) -> None:
    text = row.get("traceback")
    if not text:
        return
    folder = out / ERRORS_DIR_NAME
    folder.mkdir(exist_ok=True)
    path = folder / f"{episode_stem(row['world'], row['tracker'], row['seed'])}.txt"
    bounds.inside(out, path).write_text(text, encoding="utf-8")


def run_batch(
    plan: BatchPlan,
    out: Path,
    executor: Any,
    *,
    retry_errors: bool = False,
    progress: bool | None = None,
    log: Callable[[str], None] | None = None,
) -> BatchReport:
    """Run the plan's episodes that have no row yet in ``out/results.csv`` on ``executor``.

    Parameters
    ----------
    plan : BatchPlan
        From :func:`plan_batch`.
    out : Path
        The batch directory (created if missing).
    executor : Executor
        From :func:`~aerial_vantage.experiment.executors.make_executor` (not closed here).
    retry_errors : bool
        Also rerun episodes whose latest row is an error.
    progress : bool, optional
        Show a tqdm bar on stderr (default: when stderr is a terminal).
    log : callable, optional
        Receives one line per notable event (errors, a dead pool); default: stderr.

    Raises
    ------
    UserError
        Another batch holds ``out`` (:func:`batch_lock`), or the results file is damaged.
    """
    out = Path(out)
    with batch_lock(out):
        return _run_batch(plan, out, executor, retry_errors, progress, log)


def _run_batch(
    plan: BatchPlan,
    out: Path,
    executor: Any,
    retry_errors: bool,
    progress: bool | None,
    log: Callable[[str], None] | None,
) -> BatchReport:
    from concurrent.futures.process import BrokenProcessPool

    from tqdm import tqdm

    log = log or (lambda line: print(line, file=sys.stderr, flush=True))
    results = open_results(plan, out)
    done = results.latest()
    if plan.generated:
        folder = out / WORLDS_DIR_NAME
        folder.mkdir(exist_ok=True)
        for world in plan.generated:
            path = bounds.inside(out, folder / f"{bounds.safe_stem(world.name)}.toml")
            path.write_text(world_to_toml(world), encoding="utf-8")

    def pending(ep: Episode) -> bool:
        row = done.get(ep.key)
        return row is None or (retry_errors and row["status"] != STATUS_OK)

    record_dir = str((out / RECORDINGS_DIR_NAME).resolve())
    todo = [
        dataclasses.replace(ep, record_dir=record_dir) if ep.record else ep
        for ep in plan.episodes
        if pending(ep)
    ]
    report = BatchReport(total=len(plan.episodes), skipped=len(plan.episodes) - len(todo))
    t0 = perf_counter()
    show = sys.stderr.isatty() if progress is None else progress
    bar = tqdm(total=len(todo), unit="episode", desc="batch", file=sys.stderr, disable=not show)

    def record(ep: Episode, row: dict[str, Any]) -> None:
        results.append(row)
        report.ran += 1
        report.recorded += bool(row.get("recording"))
        if row["status"] == STATUS_OK:
            report.ok += 1
        else:
            report.failed += 1
            _error_log(out, row)
            log(f"aerial-vantage: episode {ep.label()} failed: {row['error']}")
        bar.update(1)
        bar.set_postfix(errors=report.failed, refresh=False)

    # A worker that dies (a crash in native code) breaks a local pool and every episode
    # queued on it. Those are rerun on a fresh pool; an episode lost twice is then run
    # alone, so that only the one that kills its worker is recorded as an error.
    lost: dict[tuple[str, str, int], int] = {}
    queue = list(todo)
    futures: dict[Any, Episode] = {}
    pool_broken = False
    try:
        while queue:
            together = [ep for ep in queue if lost.get(ep.key, 0) < LOST_BEFORE_ALONE]
            groups = ([together] if together else []) + [
                [ep] for ep in queue if lost.get(ep.key, 0) >= LOST_BEFORE_ALONE
            ]
            queue = []
            for group in groups:
                if pool_broken:
                    executor.restart()
                    pool_broken = False
                futures = {executor.submit(run_job, ep): ep for ep in group}
                broken = []
                for future in executor.as_completed(futures):
                    ep = futures[future]
                    try:
                        row = future.result()
                    except BrokenProcessPool:
                        broken.append(ep)
                        continue
                    except Exception as err:  # noqa: BLE001 - e.g. a dask worker killed twice
                        row = _failed_row(ep, _one_line(err))
                    record(ep, row)
                pool_broken = bool(broken)
                timed_out: set[tuple[str, str, int]] = getattr(executor, "timed_out", set())
                stopped = [ep for ep in broken if ep.key in timed_out]
                for ep in stopped:
                    timed_out.discard(ep.key)
                    if ep.record:
                        _partial_recording(ep).unlink(missing_ok=True)
                    record(ep, _timeout_row(ep, getattr(executor, "episode_timeout", None)))
                for ep in broken:
                    if ep in stopped:
                        continue
                    if stopped:  # lost to the pool broken by stopping another: not its fault
                        queue.append(ep)
                        continue
                    lost[ep.key] = lost.get(ep.key, 0) + 1
                    if len(group) == 1:
                        if ep.record:
                            # What a dead worker wrote is cut off mid-frame: unreadable.
                            _partial_recording(ep).unlink(missing_ok=True)
                        record(ep, _failed_row(ep, WORKER_DIED))
                    else:
                        queue.append(ep)
    except BaseException:
        executor.cancel(list(futures))
        raise
    finally:
        bar.close()
    report.elapsed_s = perf_counter() - t0
    latest = results.latest()
    report.rows = [latest[ep.key] for ep in plan.episodes if ep.key in latest]
    return report


# --------------------------------------------------------------------------------------
# The `batch` sub-command
# --------------------------------------------------------------------------------------


def _seed_free(world: WorldConfig) -> bool:
    """No random source of the simulation depends on its seed in this world (the laser's
    noise, the target's motion, random movers' goals, own-pose noise)."""
    s, tr = world.sensor, world.tracker
    return (
        s.noise_sigma == 0
        and s.dropout == 0
        and world.target.motion == "waypoints"
        and not any(m.motion == "random" for m in world.movers)
        and tr.odometry_sigma == 0
        and tr.odometry_drift == 0
    )


def identical_worlds(family: str, worlds: Sequence[WorldConfig]) -> list[str]:
    """Warnings for the episodes of a suite family that are bound to be identical: the same
    drawn world (up to its name and description) and no random source left to the seed."""
    seen: dict[str, str] = {}
    out = []
    for w in worlds:
        if not _seed_free(w):
            continue
        key = world_hash(dataclasses.replace(w, name="x", description=""))
        if key in seen:
            out.append(
                f"family {family!r}: episodes {seen[key]} and {w.name} are the same world "
                "with no noise and a waypoint target: they will fly the same"
            )
        else:
            seen[key] = w.name
    return out


def seed_free_worlds(worlds: Sequence[WorldConfig], seeds: Sequence[int]) -> list[str]:
    """Warnings for a batch that runs several seeds of a world in which no random source
    depends on the seed (a waypoint target, a clean laser): its episodes will be identical."""
    if len(seeds) < 2:
        return []
    return [
        f"world {w.name!r}: a waypoint target and a clean laser (no noise_sigma, no dropout): "
        f"its {len(seeds)} seeds will fly the same episode"
        for w in worlds
        if _seed_free(w)
    ]


def identical_rows(rows: Sequence[dict[str, Any]]) -> list[str]:
    """Warnings for two episodes that flew exactly the same (the same trajectory digest) with
    one tracker: in a suite, two episodes of one family; in a batch, two seeds of one world."""
    groups: dict[tuple[str, str, str], list[str]] = defaultdict(list)
    for r in rows:
        if r.get("status") == STATUS_OK and r.get("trajectory_digest"):
            family = r.get("family") or ""
            label = str(r["world"]) if family else f"seed {r['seed']}"
            group = family or f"world {r['world']}"
            groups[(str(group), str(r["tracker"]), str(r["trajectory_digest"]))].append(label)
    return [
        f"{group}, tracker {tracker!r}: {', '.join(labels)} flew identical trajectories: "
        "the seed changed nothing"
        for (group, tracker, _), labels in groups.items()
        if len(labels) > 1
    ]


PAIRED_MD = "paired.md"
PAIRED_CSV = "paired.csv"


def write_paired(
    rows: Sequence[dict[str, Any]],
    reference: str,
    out: Path,
    *,
    command: str | None = None,
    plots: bool = True,
) -> str:
    """The suite's paired statistics for a batch (each world a family, every tracker against
    ``reference``), in ``DIR/paired.md`` and ``DIR/paired.csv``; returns the terminal table."""
    from aerial_vantage.experiment.reports import write_suite_outputs
    from aerial_vantage.experiment.suite_stats import format_table, summarise_suite

    by_world = [{**r, "family": r["world"]} for r in rows]
    summary = summarise_suite(by_world, {str(r["world"]): reference for r in rows})
    write_suite_outputs(
        summary,
        by_world,
        out,
        title=f"batch: paired against {reference}",
        command=command,
        plots=plots,
        md_name=PAIRED_MD,
        csv_name=PAIRED_CSV,
    )
    return format_table(summary)


def available_cores() -> int:
    """Cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return os.cpu_count() or 1


def _out_dir(text: str) -> Path:
    """``--out``: an existing directory, or one to create in an existing directory; either
    way probed for writing now (a file is created and deleted) rather than at the end."""
    if "\0" in text:
        raise UserError(f"--out: expected a directory path, got {text!r} (a NUL character)")
    out = Path(text)
    try:
        if out.exists() and not out.is_dir():
            raise UserError(f"--out: {text!r} exists and is not a directory")
        if not out.exists() and not out.parent.is_dir():
            raise UserError(f"--out: parent directory {str(out.parent)!r} does not exist")
        probe_directory(out if out.exists() else out.parent, "--out")
    except OSError as err:
        raise UserError(f"--out: cannot use {text!r} ({err.strerror or err})") from None
    return out


def cmd_batch(args: argparse.Namespace) -> int:
    """``aerial-vantage batch``: check everything, run, summarise; 1 if any episode failed."""
    from aerial_vantage.experiment.executors import CLUSTER_INSTALL, dask_available, make_executor
    from aerial_vantage.experiment.reports import write_outputs
    from aerial_vantage.experiment.summary import summarise

    out = _out_dir(args.out)
    seeds = parse_seeds(args.seeds)
    extra = parse_tracker_classes(args.tracker_class)
    trackers = parse_trackers(args.trackers, extra)
    variants = tracker_variants(
        trackers,
        parse_param_args(args.param, trackers, bare_to=trackers[0] if len(trackers) == 1 else None),
        parse_sweeps(args.sweep, trackers),
    )
    reference = args.reference
    if reference is not None and reference not in trackers:
        raise UserError(f"--reference: {reference!r} is not one of --trackers {args.trackers!r}")
    if reference is None and "servo" in trackers and len(trackers) > 1:
        reference = "servo"
    if reference is not None:
        # The reference's rows are named by its variant (servo[gain=2]): it must be one only.
        labels = [v.label for v in variants if v.tracker == reference]
        if len(labels) == 1:
            reference = labels[0]
        elif args.reference is not None:
            raise UserError(
                f"--reference: {reference!r} runs as {len(labels)} variants ({', '.join(labels)});"
                " compare against one: sweep another tracker"
            )
        else:  # the default reference is swept: no paired statistics
            reference = None
    if args.scheduler is not None and args.executor != "dask":
        raise UserError("--scheduler: only used with --executor dask")
    if args.record_detail is not None and args.record is None:
        raise UserError("--record-detail: only used with --record lost|failed|all")
    if args.executor == "dask" and not dask_available():
        raise UserError(
            f"--executor dask needs the cluster extra (dask[distributed]): {CLUSTER_INSTALL}"
        )
    plan = plan_batch(
        args.worlds,
        trackers,
        seeds,
        steps=args.steps,
        dynamics=args.dynamics,
        generate=args.generate,
        generator_seed=args.generator_seed,
        extra_trackers=extra,
        check_trackers=False,
        record=args.record or "",
        record_detail=args.record_detail or "low",
        variants=variants,
        perception=parse_perception_args(args.perception),
    )
    for line in seed_free_worlds(plan.worlds, plan.seeds):
        print(f"aerial-vantage: WARNING: {line}", file=sys.stderr, flush=True)
    jobs = args.jobs or max(1, min(available_cores(), len(plan.episodes)))
    # Locked before the results are opened: nobody else may be appending to them.
    with batch_lock(out):
        # Started before the slow checks below, so that the workers' imports overlap with them.
        open_results(plan, out)  # a damaged results file before any worker starts
        executor = make_executor(args.executor, jobs, args.scheduler, args.episode_timeout)
        finished = False
        try:
            check_trackers_build(plan.worlds, plan.variants, extra)
            print(
                f"batch: {len(plan.worlds)} world(s) x {len(plan.trackers)} tracker(s) x "
                f"{len(plan.seeds)} seed(s) = {len(plan.episodes)} episode(s) on "
                f"{executor.description}",
                file=sys.stderr,
                flush=True,
            )
            report = run_batch(
                plan,
                out,
                executor,
                retry_errors=args.retry_errors,
                progress=None if not args.quiet else False,
            )
            finished = True
        finally:
            # After Ctrl-C or an error, running (or hung) workers are killed, not waited for.
            (executor.close if finished else getattr(executor, "terminate", executor.close))()
    for line in identical_rows(report.rows):
        print(f"aerial-vantage: WARNING: {line}", file=sys.stderr, flush=True)
    groups = summarise(report.rows)
    command = "aerial-vantage " + " ".join(sys.argv[1:]) if sys.argv[1:2] == ["batch"] else None
    table = write_outputs(groups, report.rows, out, command=command, plots=not args.no_plots)
    print(table)
    if reference is not None:
        print(write_paired(report.rows, reference, out, command=command, plots=not args.no_plots))
    print(
        f"{report.ran} episode(s) run ({report.ok} ok, {report.failed} failed), "
        f"{report.skipped} already in {out / RESULTS_NAME}, {report.elapsed_s:.1f} s; "
        f"summary in {out / SUMMARY_NAME}"
    )
    if args.record:
        print(f"{report.recorded} recording(s) kept in {out / RECORDINGS_DIR_NAME}")
    if report.errors:
        print(
            f"aerial-vantage: {report.errors} episode(s) failed; "
            f"see the error column of {out / RESULTS_NAME}",
            file=sys.stderr,
        )
        return 1
    return 0


def timeout_arg(text: str) -> float:
    """argparse type of ``--episode-timeout``: seconds in (0, 1 day]."""
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not 0 < value <= 86400:
        raise argparse.ArgumentTypeError(f"expected seconds in (0, 86400], got {text!r}")
    return value


def register(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add the ``batch`` sub-command."""
    from aerial_vantage.experiment.executors import CLUSTER_INSTALL, EXECUTORS

    p = subparsers.add_parser(
        "batch",
        help="run worlds x trackers x seeds headless, resumably",
        description="Run the cross product WORLD... x --trackers x --seeds in worker processes. "
        "Each finished episode is appended at once to DIR/results.csv; rerunning the same "
        "command resumes (episodes already there are skipped). Ends with a summary per world x "
        "tracker (also DIR/summary.md and PNG plots); exits 1 if any episode failed.",
    )
    p.add_argument(
        "worlds",
        nargs="*",
        metavar="WORLD",
        help="bundled world names or .toml paths (optional with --generate)",
    )
    p.add_argument(
        "--trackers", default="servo", help="comma-separated tracker names (default: servo)"
    )
    p.add_argument(
        "--seeds",
        default="0:10",
        help="START:STOP (stop exclusive), one seed, or a list a,b,c (default 0:10)",
    )
    p.add_argument(
        "--steps", type=steps_arg, help="control steps per episode (default: each world's)"
    )
    p.add_argument("--dynamics", default="dynamic", choices=DYNAMICS, help="helicopter dynamics")
    p.add_argument(
        "--jobs",
        type=int_in(1, bounds.MAX_JOBS, "worker processes"),
        help="worker processes (default: the cores available)",
    )
    p.add_argument(
        "--out",
        required=True,
        metavar="DIR",
        help="batch directory (results.csv, summary.md, plots)",
    )
    p.add_argument(
        "--generate",
        type=int_in(0, bounds.MAX_GENERATED, "generated worlds"),
        default=0,
        metavar="N",
        help="also run N procedurally generated worlds (named gen<S>_<k>)",
    )
    p.add_argument(
        "--generator-seed",
        type=seed_arg,
        default=0,
        metavar="S",
        help="seed the generated worlds' seeds derive from (default 0)",
    )
    p.add_argument(
        "--executor",
        default="local",
        choices=EXECUTORS,
        help=f"local process pool, or a Dask cluster ({CLUSTER_INSTALL})",
    )
    p.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="Dask scheduler to join (default: start a LocalCluster of --jobs workers)",
    )
    p.add_argument(
        "--tracker-class",
        action="append",
        metavar="NAME=MODULE:CLASS",
        help="register a tracker of your own for this batch (repeatable)",
    )
    p.add_argument(
        "--param",
        action="append",
        metavar="TRACKER.KEY=VALUE",
        help="a tracker's parameter over the world files' (repeatable; a bare KEY=VALUE with "
        "one tracker; `aerial-vantage trackers` lists them); the tracker is then named with "
        "its values in the results, e.g. vantage[newton_steps=1]",
    )
    p.add_argument(
        "--perception",
        action="append",
        metavar="KEY=VALUE",
        help="a [perception] key over the world files' (repeatable): target_filter=kalman for "
        "the Kalman target filter; target_accel_sigma, target_predict_horizon, ...",
    )
    p.add_argument(
        "--sweep",
        action="append",
        metavar="TRACKER.KEY=V1,V2,...",
        help="run the tracker once per value, each a variant named in the results "
        "(vantage[newton_steps=0], ...); several sweeps of one tracker: every combination",
    )
    p.add_argument(
        "--record",
        choices=RECORD_MODES,
        help="write rerun recordings to DIR/recordings/WORLD__TRACKER__SEED.rrd and keep those "
        "of the episodes in which the target was out of view at some step (or that failed: "
        "up to the error), of the failed ones, or of all (the workers write them: with a "
        "remote --scheduler, DIR must be on a filesystem they share)",
    )
    p.add_argument(
        "--record-detail",
        choices=("low", "full"),
        help="detail of the recordings (see `run --record-detail`; default low)",
    )
    p.add_argument(
        "--reference",
        metavar="TRACKER",
        help="compare every other tracker with this one, episode by episode (paired by world "
        "and seed), in DIR/paired.md and DIR/paired.csv (default: servo, when it runs with "
        "another tracker)",
    )
    p.add_argument(
        "--episode-timeout",
        type=timeout_arg,
        metavar="SECONDS",
        help="stop an episode that runs longer (status timeout; its worker is replaced; "
        "local executor only)",
    )
    p.add_argument(
        "--retry-errors",
        action="store_true",
        help="rerun episodes recorded as errors or timeouts",
    )
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_batch)
    return p


# --------------------------------------------------------------------------------------
# The `generate` sub-command
# --------------------------------------------------------------------------------------


def cmd_generate(args: argparse.Namespace) -> int:
    """``aerial-vantage generate``: a generated world as a world file (or on stdout)."""
    from aerial_vantage.world.generator import generate_world

    out = None
    if args.out is not None:
        out = Path(args.out)
        if out.suffix.lower() != ".toml":
            raise UserError(f"--out: expected a path ending in .toml, got {args.out!r}")
        if not out.parent.exists():
            raise UserError(f"--out: directory {str(out.parent)!r} does not exist")
        if out.exists() and not args.force:
            raise UserError(f"--out: {args.out!r} exists; pass --force to overwrite it")
        probe_directory(out.parent, "--out")
    if args.name is not None:
        bounds.check_name(args.name, "--name")
    opts: dict[str, Any] = {}
    if args.blocks is not None:
        opts["blocks"] = tuple(args.blocks)
    if args.legs is not None:
        opts["legs"] = args.legs
    world = generate_world(args.seed, **opts)
    if args.name is not None:
        world = dataclasses.replace(world, name=args.name)
    text = f"# aerial-vantage generate --seed {args.seed}\n" + world_to_toml(world)
    if out is None:
        sys.stdout.write(text)
        return 0
    out.write_text(text, encoding="utf-8")
    n_b, n_w = len(world.buildings), len(world.target.waypoints)
    print(f"{out}: {world.name}, {n_b} buildings, {n_w} waypoints, {world.steps} steps")
    return 0


def register_generate(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add the ``generate`` sub-command."""
    p = subparsers.add_parser(
        "generate",
        help="write a procedurally generated world file",
        description="Generate a city with a target path that turns corners, and write it as a "
        "world file (it loads back exactly, so runs can be repeated and shared).",
    )
    p.add_argument("--seed", type=seed_arg, required=True, help="seed of the world")
    p.add_argument("--out", metavar="PATH.toml", help="file to write (default: stdout)")
    p.add_argument("--name", help="world name (default generated_<seed>)")
    p.add_argument(
        "--blocks",
        type=int_in(3, bounds.MAX_GENERATE_BLOCKS, "blocks per side"),
        nargs=2,
        metavar=("NX", "NY"),
        help="blocks along x and y (each >= 3; default 5 5)",
    )
    p.add_argument(
        "--legs",
        type=int_in(1, bounds.MAX_LEGS, "legs"),
        help="straight legs of the target path (default 5)",
    )
    p.add_argument("--force", action="store_true", help="overwrite --out if it exists")
    p.set_defaults(func=cmd_generate)
    return p
