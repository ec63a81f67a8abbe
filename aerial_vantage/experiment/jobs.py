"""One episode of a batch: the job a worker process runs and the row of ``results.csv`` it
returns.

An :class:`Episode` is a world, a tracker and a seed with the run settings (frozen and
picklable: local workers are started with ``spawn`` and receive it by value);
:func:`run_job` runs it in the worker and never raises for a failing episode: the row then
has status ``error`` and the message. The row's columns are :func:`result_columns`: the key
(:data:`KEY_COLUMNS`), the settings a resumed row must match (:data:`SETTING_COLUMNS`), how
the run went (:data:`RUN_COLUMNS`) and the episode metrics. :func:`world_hash` and
:func:`trajectory_digest` identify an episode's world and flight.

With ``--record lost|failed|all`` the worker records the episode to rerun as it runs and keeps
the recording as ``DIR/recordings/WORLD__TRACKER__SEED.rrd`` if :func:`wants_recording`, else
deletes it.

Main names: :class:`Episode`, :func:`run_job`, :func:`result_columns`,
:func:`is_timing_column`, :func:`world_hash`, :func:`trajectory_digest`.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import socket
import traceback
from dataclasses import dataclass
from pathlib import Path
from time import perf_counter, process_time
from typing import Any

import numpy as np

from aerial_vantage.config import WorldConfig
from aerial_vantage.experiment.layout import episode_stem
from aerial_vantage.experiment.results_file import CHECK_COLUMN
from aerial_vantage.world.world_writer import world_to_toml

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
