"""The ``suite`` and ``suites`` sub-commands: arguments in,
:func:`~aerial_vantage.experiment.suite.run_suite`, then the paired table on stdout.

Main names: :func:`register` (both sub-commands), :func:`cmd_suite`, :func:`cmd_suites`.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from aerial_vantage import bounds
from aerial_vantage.argtypes import int_in, steps_arg, timeout_arg
from aerial_vantage.cli.batch import parse_tracker_classes
from aerial_vantage.errors import UserError
from aerial_vantage.experiment.batch import parse_trackers
from aerial_vantage.experiment.jobs import RECORD_MODES
from aerial_vantage.experiment.layout import RECORDINGS_DIR_NAME, RESULTS_NAME
from aerial_vantage.experiment.suite import DEFAULT_TRACKERS, run_suite
from aerial_vantage.experiment.suite_file import MAX_FAMILY_EPISODES
from aerial_vantage.experiment.suite_parse import load_suite


def cmd_suite(args: argparse.Namespace) -> int:
    """``aerial-vantage suite``: draw, check, run, compare; 1 if any episode failed."""
    from aerial_vantage.experiment.suite_tables import format_table

    extra = parse_tracker_classes(args.tracker_class)
    trackers = parse_trackers(args.trackers, extra)
    if args.record_detail is not None and args.record is None:
        raise UserError("--record-detail: only used with --record lost|failed|all")
    command = "aerial-vantage " + " ".join(sys.argv[1:]) if sys.argv[1:2] == ["suite"] else None
    run = run_suite(
        args.suite,
        args.out,
        trackers,
        families=[f.strip() for f in args.families.split(",")] if args.families else None,
        episodes=args.episodes,
        steps=args.steps,
        jobs=args.jobs,
        executor=args.executor,
        scheduler=args.scheduler,
        extra_trackers=extra,
        params=args.param,
        sweeps=args.sweep,
        perception=args.perception,
        sets=args.set,
        record=args.record or "",
        record_detail=args.record_detail or "low",
        episode_timeout=args.episode_timeout,
        retry_errors=args.retry_errors,
        plots=not args.no_plots,
        progress=None if not args.quiet else False,
        command=command,
    )
    report, out = run.report, Path(args.out)
    print(format_table(run.summary))
    print(
        f"{report.ran} run(s) ({report.ok} ok, {report.failed} failed), {report.skipped} "
        f"already in {out / RESULTS_NAME}, {report.elapsed_s:.1f} s; summary in "
        f"{out / 'summary.md'}; episodes as world files in {out / 'worlds'}"
    )
    if args.record:
        print(f"{report.recorded} recording(s) kept in {out / RECORDINGS_DIR_NAME}")
    if report.errors:
        print(
            f"aerial-vantage: {report.errors} run(s) failed; see the error column of "
            f"{out / RESULTS_NAME}",
            file=sys.stderr,
        )
        return 1
    return 0


def cmd_suites(args: argparse.Namespace) -> int:
    """``aerial-vantage suites``: the bundled suites and their families."""
    from aerial_vantage.experiment.suite_file import bundled_suites

    for name in bundled_suites():
        suite = load_suite(name)
        print(f"{name}: {suite.description}")
        for f in suite.families:
            kind = "planar" if f.planar else "3-D"
            print(f"  {f.name} ({kind}, {f.episodes} episodes x {f.steps} steps): {f.description}")
    return 0


def register(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add the ``suite`` and ``suites`` sub-commands."""
    from aerial_vantage.experiment.executors import CLUSTER_INSTALL, EXECUTORS

    p = subparsers.add_parser(
        "suite",
        help="run a benchmark suite: drawn episodes x trackers, compared in pairs",
        description="Draw every episode of the suite's families (each from its own seed), "
        "write them to DIR/worlds/, run them with every tracker (rows appended to "
        "DIR/results.csv as episodes finish; rerun to resume) and compare each tracker with "
        "the suite's reference tracker episode by episode: DIR/summary.md, DIR/summary.csv "
        "and plots. Exits 1 if any episode failed.",
    )
    p.add_argument("suite", help="a bundled suite name (see `aerial-vantage suites`) or a path")
    p.add_argument(
        "--trackers",
        default=",".join(DEFAULT_TRACKERS),
        help="comma-separated trackers (default vantage,sde,servo; planar families run their "
        "planar counterparts)",
    )
    p.add_argument("--families", help="comma-separated families to run (default: all)")
    p.add_argument(
        "--episodes",
        type=int_in(1, MAX_FAMILY_EPISODES, "episodes per family"),
        help="at most this many episodes per family",
    )
    p.add_argument(
        "--steps", type=steps_arg, help="control steps per episode (default: the suite's)"
    )
    p.add_argument(
        "--jobs",
        type=int_in(1, bounds.MAX_JOBS, "worker processes"),
        help="worker processes (default: the cores)",
    )
    p.add_argument("--out", required=True, metavar="DIR", help="suite output directory")
    p.add_argument(
        "--executor",
        default="local",
        choices=EXECUTORS,
        help=f"local process pool, or a Dask cluster ({CLUSTER_INSTALL})",
    )
    p.add_argument("--scheduler", metavar="ADDRESS", help="Dask scheduler to join")
    p.add_argument(
        "--tracker-class",
        action="append",
        metavar="NAME=MODULE:CLASS",
        help="register a tracker of your own (repeatable)",
    )
    p.add_argument(
        "--record",
        choices=RECORD_MODES,
        help="keep rerun recordings of the episodes that lost the target (lost), failed, or all",
    )
    p.add_argument("--record-detail", choices=("low", "full"), help="detail of the recordings")
    p.add_argument(
        "--param",
        action="append",
        metavar="TRACKER.KEY=VALUE",
        help="a tracker's parameter (repeatable), naming the tracker as it runs in a family "
        "(vantage2d in a planar one); it is then named with its values in the results",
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
        help="a [sensor], [tracker], [perception] or [detector] key written into every drawn "
        "world (repeatable; checked as in a world file): sensor.detector=oracle, "
        "tracker.odometry_sigma=0.05, detector.follow_in_part=true, "
        "detector.tracks.part_ratio=3, ... -- the same episodes otherwise, to pair two runs",
    )
    p.add_argument(
        "--sweep",
        action="append",
        metavar="TRACKER.KEY=V1,V2,...",
        help="run the tracker once per value, each a variant named in the results "
        "(vantage[newton_steps=0], ...), each compared with the reference",
    )
    p.add_argument(
        "--episode-timeout",
        type=timeout_arg,
        metavar="SECONDS",
        help="stop an episode that runs longer (status timeout; its worker is replaced)",
    )
    p.add_argument(
        "--retry-errors", action="store_true", help="rerun episodes recorded as errors or timeouts"
    )
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_suite)
    s = subparsers.add_parser("suites", help="list the bundled benchmark suites")
    s.set_defaults(func=cmd_suites)
    return p
