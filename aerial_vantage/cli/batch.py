"""The ``batch`` sub-command: arguments in, a checked
:func:`~aerial_vantage.experiment.batch.plan_batch`, a
:func:`~aerial_vantage.experiment.batch.run_batch` under the batch's lock, then the summary
(and with ``--reference`` the paired statistics,
:func:`~aerial_vantage.experiment.reports.write_paired`) in ``DIR``.

Main names: :func:`register` / :func:`cmd_batch` (``batch``), :func:`parse_seeds`,
:func:`parse_tracker_classes` (also the ``suite`` sub-command's).
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from aerial_vantage import bounds
from aerial_vantage.argtypes import (
    _out_dir,
    int_in,
    seed_arg,
    steps_arg,
    timeout_arg,
)
from aerial_vantage.errors import UserError
from aerial_vantage.experiment.batch import (
    check_trackers_build,
    open_results,
    parse_trackers,
    plan_batch,
    run_batch,
)
from aerial_vantage.experiment.executors import available_cores
from aerial_vantage.experiment.identical import identical_rows, seed_free_worlds
from aerial_vantage.experiment.jobs import DYNAMICS, RECORD_MODES, _one_line
from aerial_vantage.experiment.layout import RECORDINGS_DIR_NAME, RESULTS_NAME, SUMMARY_NAME
from aerial_vantage.experiment.parameters import (
    parse_param_args,
    parse_perception_args,
    parse_sweeps,
    parse_world_sets,
    tracker_variants,
)
from aerial_vantage.experiment.results_file import batch_lock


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


def cmd_batch(args: argparse.Namespace) -> int:
    """``aerial-vantage batch``: check everything, run, summarise; 1 if any episode failed."""
    from aerial_vantage.experiment.executors import CLUSTER_INSTALL, dask_available, make_executor
    from aerial_vantage.experiment.reports import write_outputs, write_paired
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
        sets=parse_world_sets(args.set),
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
        help="a [perception] key over the world files' (repeatable): target_filter=imm or "
        "kalman for a target filter; target_accel_sigma, target_predict_horizon, ...",
    )
    p.add_argument(
        "--set",
        action="append",
        metavar="TABLE.KEY=VALUE",
        help="a [sensor], [tracker], [perception] or [detector] key written into every world "
        "(repeatable; checked as in a world file): sensor.detector=oracle, "
        "detector.follow_in_part=true, detector.tracks.part_ratio=3, ...",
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
