"""Benchmark suites: every episode of every family drawn, run as a batch, compared in pairs.

``aerial-vantage suite SUITE --trackers vantage,sde,servo --out DIR`` draws each family's
episodes (:mod:`~aerial_vantage.experiment.suite_draw`), writes them to ``DIR/worlds/`` (any
one reruns alone: ``aerial-vantage run DIR/worlds/X.toml --tracker T --seed S``, the seed
from ``results.csv``), and runs them with the batch machinery (rows written as episodes
finish, resume, failure isolation, ``--record``, Dask). The summary compares every tracker
with the suite's reference tracker episode by episode
(:mod:`~aerial_vantage.experiment.suite_stats`).

The same trackers run in every family under the same rules. A planar family runs the planar
counterpart of each tracker (``vantage`` -> ``vantage2d``, ``sde`` -> ``sde2d``, ``servo`` ->
``servo2d``; its reference likewise), and a stealth family (one with ``exposure_slack``) adds
the stealth tracker, whose lookout distance L is then the family's slack; the ``exposed``
metric of every tracker of that family is judged at that one slack.

:func:`run_suite` is the whole of it as a function (the command line's sub-commands are in
:mod:`aerial_vantage.cli.suite`).
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from aerial_vantage.argtypes import _out_dir
from aerial_vantage.config import WorldConfig
from aerial_vantage.errors import UserError
from aerial_vantage.experiment.batch import (
    BatchPlan,
    BatchReport,
    check_trackers_build,
    open_results,
    parse_trackers,
    run_batch,
)
from aerial_vantage.experiment.executors import available_cores
from aerial_vantage.experiment.identical import identical_rows, identical_worlds
from aerial_vantage.experiment.jobs import Episode, world_hash
from aerial_vantage.experiment.results_file import batch_lock
from aerial_vantage.experiment.suite_draw import draw_world
from aerial_vantage.experiment.suite_file import FamilyConfig, SuiteConfig
from aerial_vantage.experiment.suite_parse import load_suite

if TYPE_CHECKING:
    from aerial_vantage.experiment.suite_stats import SuiteSummary

DEFAULT_TRACKERS = ("vantage", "sde", "servo")
"""The trackers a suite runs unless told otherwise."""
PLANAR_COUNTERPART = {"vantage": "vantage2d", "sde": "sde2d", "servo": "servo2d"}
"""The planar tracker that stands for a 3-D one in a planar family."""
PLANAR_TRACKERS = ("vantage2d", "sde2d", "servo2d", "stealth2d")
STEALTH_TRACKER = "stealth2d"


def family_trackers(family: FamilyConfig, trackers: Sequence[str]) -> list[str]:
    """The trackers that run in ``family``: the given 3-D ones in a 3-D family; their planar
    counterparts (and planar ones as given) in a planar family, plus the stealth tracker in
    a stealth family. A tracker of your own (``--tracker-class``) runs everywhere as it is."""
    out: list[str] = []
    for name in trackers:
        if family.planar:
            name = PLANAR_COUNTERPART.get(name, name)
        elif name in PLANAR_TRACKERS:
            continue
        if name not in out:
            out.append(name)
    if family.exposure_slack is not None and STEALTH_TRACKER not in out:
        out.append(STEALTH_TRACKER)
    return out


def family_reference(family: FamilyConfig, reference: str) -> str:
    """The reference tracker of ``family`` (the planar counterpart in a planar family)."""
    return PLANAR_COUNTERPART.get(reference, reference) if family.planar else reference


@dataclass(frozen=True)
class SuitePlan:
    """A suite's episodes, checked, with what the summary needs."""

    suite: SuiteConfig
    batch: BatchPlan
    families: tuple[FamilyConfig, ...]
    reference: dict[str, str]
    """Family -> its reference tracker."""
    warnings: tuple[str, ...] = ()
    """Families whose episodes are bound to come out identical."""


def plan_suite(
    suite: SuiteConfig,
    trackers: Sequence[str],
    *,
    families: Sequence[str] | None = None,
    episodes: int | None = None,
    steps: int | None = None,
    extra_trackers: dict[str, str] | None = None,
    record: str = "",
    record_detail: str = "low",
    params: Sequence[str] | None = None,
    sweeps: Sequence[str] | None = None,
    perception: Sequence[str] | None = None,
    sets: Sequence[str] | None = None,
) -> SuitePlan:
    """Draw the episodes and list the jobs, episode-major (episode 0 of every family and
    tracker, then episode 1, ...), so that a suite stopped early covers every family.

    ``episodes`` caps each family's episode count; ``steps`` overrides every family's.
    ``params`` and ``sweeps`` are ``--param TRACKER.KEY=VALUE`` and ``--sweep
    TRACKER.KEY=V1,V2`` items, naming a tracker as it runs in a family (``vantage2d`` in a
    planar one); a swept tracker runs as one variant per value, named by its values
    (``vantage[newton_steps=1]``). The reference tracker cannot be swept. ``perception``
    items (``--perception KEY=VALUE``) go over every drawn world's ``[perception]``, and
    ``sets`` items (``--set TABLE.KEY=VALUE``) into every drawn world's ``[sensor]``,
    ``[tracker]`` or ``[perception]`` table (so that a run of the same episodes with the
    cluster detector or own-pose noise pairs with one without, episode by episode)."""
    from aerial_vantage.experiment.parameters import (
        TrackerVariant,
        parse_param_args,
        parse_perception_args,
        parse_sweeps,
        parse_world_sets,
        tracker_variants,
        with_perception,
        with_world_sets,
    )

    chosen = [suite.family(n) for n in families] if families else list(suite.families)
    if not chosen:
        raise UserError("--families: expected at least one family name")
    extra = dict(extra_trackers or {})
    runnable = sorted({t for f in chosen for t in family_trackers(f, trackers)})
    # one tracker run: a bare KEY=VALUE is its parameter, as for `batch`
    cli_params = parse_param_args(
        params, runnable, bare_to=runnable[0] if len(runnable) == 1 else None
    )
    cli_sweeps = parse_sweeps(sweeps, runnable)
    cli_perception = parse_perception_args(perception)
    cli_sets = parse_world_sets(sets)
    jobs: list[tuple[int, int, Episode]] = []
    worlds: list[WorldConfig] = []
    warnings: list[str] = []
    reference: dict[str, str] = {}
    for fi, family in enumerate(chosen):
        n = family.episodes if episodes is None else min(episodes, family.episodes)
        names = family_trackers(family, trackers)
        if not names:
            raise UserError(
                f"--trackers: none of {', '.join(trackers)} runs in family {family.name!r} "
                f"({'planar' if family.planar else '3-D'})"
            )
        ref = family_reference(family, suite.reference)
        if ref in cli_sweeps:
            raise UserError(f"--sweep: the reference tracker {ref!r} cannot be swept")
        variants = tracker_variants(names, cli_params, cli_sweeps)
        reference[family.name] = next((v.label for v in variants if v.tracker == ref), ref)
        fixed: dict[str, dict[str, float]] = {}
        if family.exposure_slack is not None:
            # The stealth tracker plans with the slack it is judged at.
            fixed[STEALTH_TRACKER] = {"lookout": float(family.exposure_slack)}
        family_worlds = []
        for k in range(n):
            for wi in range(max(1, len(family.worlds))):
                world, seed = draw_world(suite, family, k, wi)
                world = with_world_sets(with_perception(world, cli_perception), cli_sets)
                family_worlds.append(world)
                for v in variants:
                    values = {**fixed.get(v.tracker, {}), **v.params_dict()}
                    ep = Episode(
                        world,
                        v.label,
                        seed,
                        int(family.steps if steps is None else steps),
                        "dynamic",
                        world_hash(world),
                        tuple(sorted(extra.items())),
                        record,
                        record_detail,
                        family=family.name,
                        mobility=family.mobility,
                        tracker_params=tuple(sorted(values.items())),
                        exposure_slack=family.exposure_slack,
                        base_tracker=v.tracker if v.params else "",
                    )
                    jobs.append((k, fi, ep))
        check_trackers_build(
            family_worlds[:1],
            [
                TrackerVariant(
                    v.tracker,
                    tuple(sorted({**fixed.get(v.tracker, {}), **v.params_dict()}.items())),
                )
                for v in variants
            ],
            extra,
        )
        worlds += family_worlds
        warnings += identical_worlds(family.name, family_worlds)
    jobs.sort(key=lambda j: (j[0], j[1]))
    episodes_ = tuple(ep for _, _, ep in jobs)
    names_ = [w.name for w in worlds]
    if len(set(names_)) != len(names_):
        raise UserError(f"suite {suite.name!r}: two drawn episodes share a world name")
    all_trackers = tuple(dict.fromkeys(ep.tracker for ep in episodes_))
    batch = BatchPlan(
        episodes_,
        tuple(worlds),
        all_trackers,
        tuple(sorted({ep.seed for ep in episodes_})),
        tuple(worlds),
    )
    return SuitePlan(suite, batch, tuple(chosen), reference, tuple(warnings))


# --------------------------------------------------------------------------------------
# The `suite` sub-command
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SuiteRun:
    """What :func:`run_suite` ran and found."""

    plan: SuitePlan
    """The drawn episodes and each family's reference tracker."""
    report: BatchReport
    """The batch's counts (ran, ok, failed, skipped) and every row of ``results.csv``."""
    summary: SuiteSummary
    """The paired comparison with the reference tracker (``summary.md`` / ``summary.csv``)."""

    @property
    def rows(self) -> list[dict[str, Any]]:
        """Every run of the suite, as its row of ``results.csv``."""
        return list(self.report.rows)


def run_suite(
    suite: str | Path | SuiteConfig,
    out: str | Path,
    trackers: Sequence[str] = DEFAULT_TRACKERS,
    *,
    families: Sequence[str] | None = None,
    episodes: int | None = None,
    steps: int | None = None,
    jobs: int | None = None,
    executor: str = "local",
    scheduler: str | None = None,
    extra_trackers: dict[str, str] | None = None,
    params: Sequence[str] | None = None,
    sweeps: Sequence[str] | None = None,
    perception: Sequence[str] | None = None,
    sets: Sequence[str] | None = None,
    record: str = "",
    record_detail: str = "low",
    episode_timeout: float | None = None,
    retry_errors: bool = False,
    plots: bool = True,
    progress: bool | None = False,
    command: str | None = None,
    log: Callable[[str], None] | None = None,
) -> SuiteRun:
    """Draw a suite's episodes, run them with ``trackers`` in ``out`` and compare each
    tracker with the suite's reference, episode by episode: the Python form of
    ``aerial-vantage suite`` (the same files in ``out``: ``results.csv``, ``worlds/``,
    ``summary.md``, ``summary.csv``, plots). Rerun with the same ``out`` to resume.

    Parameters
    ----------
    suite : str, Path or SuiteConfig
        A bundled suite name (``"quick"``, ``"standard"``), a suite file, or a loaded suite.
    out : str or Path
        The output directory (created in an existing parent if missing).
    trackers : sequence of str
        3-D tracker names; planar families run their planar counterparts.
    families, episodes, steps
        Run only these families, at most ``episodes`` per family, ``steps`` per episode.
    jobs : int, optional
        Worker processes (default: the usable cores, at most one per run).
    executor, scheduler
        ``"local"`` (a process pool) or ``"dask"`` (with ``scheduler``'s address, or a
        local cluster).
    extra_trackers : dict, optional
        Trackers of your own, ``{"name": "module:Class"}``.
    params, sweeps, perception, sets
        ``"TRACKER.KEY=VALUE"``, ``"TRACKER.KEY=V1,V2"``, ``"KEY=VALUE"`` and
        ``"TABLE.KEY=VALUE"`` items, as ``--param``, ``--sweep``, ``--perception`` and
        ``--set`` take them.
    record, record_detail
        Keep rerun recordings (``"lost"``, ``"failed"`` or ``"all"``) at this detail.
    episode_timeout : float, optional
        Stop an episode that runs longer (seconds; the local executor only).
    retry_errors : bool
        Rerun the episodes recorded as errors or timeouts.
    plots : bool
        Write the summary's PNG plots.
    progress : bool, optional
        A tqdm bar on stderr (``None``: when stderr is a terminal).
    command : str, optional
        The command line written at the head of ``summary.md``.
    log : callable, optional
        Receives each line for the user: the warnings, and the run's size and executor
        (default: printed to stderr).

    Raises
    ------
    UserError
        A bad suite, tracker, parameter or output directory (the message names it).

    Examples
    --------
    >>> from aerial_vantage import run_suite
    >>> run = run_suite("quick", "runs/quick", ["vantage", "servo"], episodes=1)  # doctest: +SKIP
    >>> run.summary.get("POOLED", "vantage").visible.mean  # doctest: +SKIP
    """
    from aerial_vantage.experiment.executors import CLUSTER_INSTALL, dask_available, make_executor
    from aerial_vantage.experiment.reports import write_suite_outputs
    from aerial_vantage.experiment.suite_stats import summarise_suite

    say = log or _stderr
    out = _out_dir(str(out))
    trackers = parse_trackers(",".join(trackers), dict(extra_trackers or {}))
    config = suite if isinstance(suite, SuiteConfig) else load_suite(suite)
    if scheduler is not None and executor != "dask":
        raise UserError("--scheduler: only used with --executor dask")
    if executor == "dask" and not dask_available():
        raise UserError(
            f"--executor dask needs the cluster extra (dask[distributed]): {CLUSTER_INSTALL}"
        )
    plan = plan_suite(
        config,
        trackers,
        families=families,
        episodes=episodes,
        steps=steps,
        extra_trackers=extra_trackers,
        record=record,
        record_detail=record_detail,
        params=params,
        sweeps=sweeps,
        perception=perception,
        sets=sets,
    )
    for line in plan.warnings:
        say(f"aerial-vantage: WARNING: {line}")
    batch = plan.batch
    workers = jobs or max(1, min(available_cores(), len(batch.episodes)))
    with batch_lock(out):
        open_results(batch, out)  # a damaged results file before any worker starts
        pool = make_executor(executor, workers, scheduler, episode_timeout)
        finished = False
        try:
            say(
                f"suite {config.name}: {len(plan.families)} family(ies), "
                f"{len(batch.worlds)} episode(s) x their trackers = {len(batch.episodes)} "
                f"run(s) on {pool.description}"
            )
            report = run_batch(batch, out, pool, retry_errors=retry_errors, progress=progress)
            finished = True
        finally:
            # After Ctrl-C or an error, running (or hung) workers are killed, not waited for.
            (pool.close if finished else getattr(pool, "terminate", pool.close))()
    for line in identical_rows(report.rows):
        say(f"aerial-vantage: WARNING: {line}")
    summary = summarise_suite(report.rows, plan.reference, seed=config.seed)
    write_suite_outputs(
        summary, report.rows, out, title=f"suite {config.name}", command=command, plots=plots
    )
    return SuiteRun(plan, report, summary)


def _stderr(line: str) -> None:
    print(line, file=sys.stderr, flush=True)
