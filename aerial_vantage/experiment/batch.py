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

This module plans and runs a batch. Main names: :func:`plan_batch` (arguments -> worlds ->
episodes, every check before any work starts), :func:`run_batch` (the episodes without a row
on an executor), :func:`open_results`. One episode and its row are in
:mod:`~aerial_vantage.experiment.jobs` (:class:`~aerial_vantage.experiment.jobs.Episode`,
:func:`~aerial_vantage.experiment.jobs.run_job`), the append-only CSV and the batch's lock in
:mod:`~aerial_vantage.experiment.results_file`, and the ``batch`` sub-command in
:mod:`aerial_vantage.cli.batch`.
"""

from __future__ import annotations

import dataclasses
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from time import perf_counter
from typing import Any

import numpy as np

from aerial_vantage import bounds
from aerial_vantage.config import WorldConfig
from aerial_vantage.errors import ParameterError, UserError
from aerial_vantage.experiment.jobs import (
    DYNAMICS,
    RECORD_MODES,
    STATUS_OK,
    Episode,
    _failed_row,
    _one_line,
    _partial_recording,
    _timeout_row,
    result_columns,
    run_job,
    world_hash,
)
from aerial_vantage.experiment.layout import (
    ERRORS_DIR_NAME,
    RECORDINGS_DIR_NAME,
    RESULTS_NAME,
    WORLDS_DIR_NAME,
    episode_stem,
)
from aerial_vantage.experiment.parameters import (
    TrackerVariant,
    check_world_params,
    episode_params,
    with_perception,
    with_world_sets,
)
from aerial_vantage.experiment.results_file import ResultsFile, _cell, batch_lock
from aerial_vantage.world.world_file import load_world
from aerial_vantage.world.world_writer import world_to_toml

# --------------------------------------------------------------------------------------
# Planning: arguments -> worlds -> episodes (every check before any work starts)
# --------------------------------------------------------------------------------------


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
    sets: Sequence[tuple[str, str, Any]] = (),
) -> BatchPlan:
    """Load / generate the worlds and list the episodes, seed-major (every world and tracker
    of seed 0, then of seed 1, ...), so that a batch stopped early covers all of them.
    ``perception`` goes over every world's ``[perception]``, and ``sets`` (``--set``, as
    :func:`~aerial_vantage.experiment.parameters.parse_world_sets` reads them) into its
    tables.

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
    worlds = [with_world_sets(with_perception(w, perception), sets) for w in worlds]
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
