"""The sub-commands of one episode: ``run`` (fly it, optionally recorded, and print its
summary), ``inspect`` (one sweep from a pose, and the occlusion planes perception finds) and
``view`` (open a recording in the rerun viewer).

Main names: :func:`register` (the three sub-commands), :func:`cmd_run`, :func:`cmd_inspect`,
:func:`cmd_view`; and ``run``'s helpers :func:`run_tracker_name`, :func:`check_tracker_params`,
:func:`close_all`.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from typing import Any

from aerial_vantage.argtypes import coordinate, finite_float, output_path, seed_arg, steps_arg
from aerial_vantage.errors import ParameterError, UserError


def check_tracker_params(world: Any, tracker: str, params: dict[str, Any], cli: dict) -> None:
    """Build ``tracker`` for ``world`` once, so that a parameter it rejects is reported
    before the episode, naming where it came from: ``--param KEY`` (a key of ``cli``) or
    the world file's ``tracker.KEY`` or ``tracker.params.TRACKER.KEY``."""
    from aerial_vantage.experiment.episode import tracker_context
    from aerial_vantage.experiment.parameters import check_world_params
    from aerial_vantage.tracking.registry import make_tracker

    check_world_params(world, [tracker])
    try:
        make_tracker(tracker, tracker_context(world, world.sensor), params)
    except ParameterError as err:
        own = world.tracker.tracker_params.get(tracker, {})
        table = f"tracker.params.{tracker}" if err.key in own else "tracker"
        where = f"--param {err.key}" if err.key in cli else f"{world.source}: {table}.{err.key}"
        raise UserError(f"{where}: {err}") from None


def close_all(closers: list[Any], failed: bool) -> None:
    """Call ``close()`` on each of ``closers``; after a failure (``failed``) an error in a
    close is reported on one line and swallowed, so that it never hides the first error."""
    for thing in closers:
        try:
            thing.close()
        except Exception as err:  # noqa: BLE001 - the episode's own error comes first
            if not failed:
                raise
            print(
                f"aerial-vantage: also, closing {type(thing).__name__} failed: {err}",
                file=sys.stderr,
            )


# ---------------------------------------------------------------------------------- run


def run_tracker_name(tracker: str | None, tracker_class: str | None) -> str:
    """The tracker ``run`` flies: ``--tracker`` (default servo), or the class of
    ``--tracker-class [NAME=]MODULE:CLASS``, registered for this run under NAME (default: the
    class's ``name``)."""
    from aerial_vantage.tracking.registry import TRACKERS, available_trackers, load_tracker_class

    if tracker_class is None:
        name = tracker or "servo"
        known = available_trackers()
        if name not in known:
            raise UserError(
                f"--tracker: unknown tracker {name!r}; expected one of {', '.join(sorted(known))}"
            )
        return name
    if tracker is not None:
        raise UserError("--tracker-class: runs the class it names; drop --tracker")
    name, sep, target = tracker_class.rpartition("=")
    cls = load_tracker_class(target, "--tracker-class")
    if not sep:
        name = str(getattr(cls, "name", "") or cls.__name__)
    if not name.strip():
        raise UserError(f"--tracker-class: expected [NAME=]MODULE:CLASS, got {tracker_class!r}")
    TRACKERS[name] = target
    return name


def cmd_run(args: argparse.Namespace) -> int:
    if args.video is not None:  # the GL backend must be chosen before mujoco is imported
        from aerial_vantage.recording.video import prepare_video

        prepare_video(args.video)
    from aerial_vantage.experiment import run_episode
    from aerial_vantage.experiment.metrics import record_columns, record_row
    from aerial_vantage.world.world_file import load_world

    record = output_path(args.record, "--record", (".rrd",))
    metrics_path = output_path(args.metrics, "--metrics", (".json",))
    trajectory = output_path(args.trajectory, "--trajectory", (".csv",))
    world = load_world(args.world)
    steps = args.steps if args.steps is not None else world.steps
    args.tracker = run_tracker_name(args.tracker, args.tracker_class)
    from aerial_vantage.experiment.parameters import (
        episode_params,
        parse_param_args,
        parse_perception_args,
        parse_world_sets,
        with_perception,
        with_world_sets,
    )

    world = with_perception(world, parse_perception_args(args.perception))
    world = with_world_sets(world, parse_world_sets(args.set))

    cli_params = parse_param_args(args.param, [args.tracker], bare_to=args.tracker).get(
        args.tracker, {}
    )
    params = dict(cli_params)
    if args.lookout is not None:
        if args.tracker != "stealth2d":
            raise UserError("--lookout: only the stealth2d tracker has a lookout distance")
        if not args.lookout > 0:
            raise UserError(f"--lookout: expected a distance > 0 m, got {args.lookout}")
        params["lookout"] = args.lookout
    all_params = episode_params(world, args.tracker, params)
    check_tracker_params(world, args.tracker, all_params, cli_params)

    observers = []
    if record is not None:
        from aerial_vantage.recording import RerunRecorder

        observers.append(RerunRecorder(record, detail=args.record_detail))
    frame_observers = []
    if args.video is not None:
        from aerial_vantage.recording.video import VideoRecorder

        frame_observers.append(VideoRecorder(args.video, label=f"{world.name} / {args.tracker}"))
    bar = None
    if sys.stderr.isatty() and not args.quiet:
        from tqdm import tqdm

        bar = tqdm(
            total=steps,
            desc=f"{world.name}/{args.tracker}",
            unit="step",
            delay=2.0,
            file=sys.stderr,
            leave=False,
        )
    failed = True
    try:
        result = run_episode(
            world,
            args.tracker,
            steps=steps,
            seed=args.seed,
            dynamics=args.dynamics,
            mobility=args.mobility,
            tracker_params=params,
            observers=observers,
            progress=(lambda _k: bar.update(1)) if bar is not None else None,
            frame_observers=frame_observers,
        )
        failed = False
    finally:
        # After an error too: the steps run stay in the recording.
        close_all(([bar] if bar is not None else []) + frame_observers + observers, failed)
    print(result.summary_line())
    if metrics_path is not None:
        payload = {
            "world": result.world,
            "tracker": result.tracker,
            "seed": result.seed,
            "params": params,
            **result.metrics,
        }
        metrics_path.write_text(json.dumps(payload, indent=2) + "\n")
    if trajectory is not None:
        with trajectory.open("w", newline="") as fh:
            writer = csv.writer(fh)
            writer.writerow(record_columns())
            writer.writerows(record_row(r) for r in result.records)
    for warning in result.warnings:
        print(f"aerial-vantage: MuJoCo warning: {warning}", file=sys.stderr)
    return 0


# ---------------------------------------------------------------------------------- inspect


def cmd_inspect(args: argparse.Namespace) -> int:
    """Place the helicopters, take one sweep, and show what perception made of it."""
    import numpy as np

    from aerial_vantage.perception import TrackerState
    from aerial_vantage.perception.describe import describe_scene
    from aerial_vantage.perception.detector_settings import cluster_detector
    from aerial_vantage.perception.pipeline import Perception
    from aerial_vantage.sim import Simulation
    from aerial_vantage.world.geometry import points_in_boxes, world_boxes
    from aerial_vantage.world.world_file import load_world

    json_path = output_path(args.json, "--json", (".json",))
    record = output_path(args.record, "--record", (".rrd",))
    world = load_world(args.world)
    boxes = world_boxes(world)
    for option, point in (("--pose", args.pose), ("--target", args.target)):
        if point is not None and (
            point[2] <= 0 or bool(points_in_boxes(boxes, np.array([point]))[0].any())
        ):
            raise UserError(f"{option}: {point} is inside a building or below the ground")
    sim = Simulation(world, seed=args.seed)
    far = np.asarray(args.pose) + np.array([0.0, 0.0, 1e4])  # out of sight unless given
    sim.place(tracker=args.pose, target=args.target if args.target is not None else far)
    scan = sim.sweep()
    if world.sensor.detector == "cluster":
        # the range-only detector, cued where the target was placed: its labels, not the
        # simulator's, are what perception is handed (as in an episode's first scan)
        cue = args.target if args.target is not None else far
        found = cluster_detector(cue, world.tracker.max_speed, world.detector)(scan, None, sim.time)
        scan = scan.relabelled(found.mask)
    state = TrackerState(
        sim.body_position("tracker"), np.zeros(3), sim.heading("tracker"), sim.time
    )
    scene = Perception()(scan, state, planar=args.planar)
    info = describe_scene(scene)
    if json_path is not None:
        json_path.write_text(json.dumps(info, indent=2) + "\n")
    print(
        f"{world.name}: tracker at {tuple(round(x, 2) for x in args.pose)}, "
        f"{len(scene.planes)} occlusion planes, range-surface coverage "
        f"{100 * info['range_surface']['coverage']:.1f}%, target "
        f"{'detected' if scene.target.detected else 'not detected'}"
    )
    for i, plane in enumerate(info["planes"]):
        fmt = lambda v: "(" + ", ".join(f"{x:.2f}" for x in v) + ")"  # noqa: E731
        print(
            f"  plane {i:>3} {plane['kind']:<10} "
            f"B_e {fmt(plane['edge_start'])} -> {fmt(plane['edge_end'])}  "
            f"n {fmt(plane['n_hat'])}  r {fmt(plane['r_hat'])}  p {fmt(plane['p_hat'])}"
        )
    if scene.target.detected:
        print(f"  target estimate {tuple(round(float(x), 2) for x in scene.target.position)}")
    if record is not None:
        from aerial_vantage.recording import record_snapshot

        record_snapshot(record, world, scan, scene, sim.body_position("target"))
    return 0


# ---------------------------------------------------------------------------------- view


def cmd_view(args: argparse.Namespace) -> int:
    from aerial_vantage.recording.view import print_recording_info, view_recording

    if args.info:
        return print_recording_info(args.recording)
    return view_recording(args.recording)


# ---------------------------------------------------------------------------------- parser


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``run``, ``inspect`` and ``view`` sub-commands."""
    run = sub.add_parser(
        "run",
        help="run one tracking episode",
        description="Run one tracking episode and print a one-line summary.",
    )
    run.add_argument(
        "world", help="bundled world name (see `aerial-vantage worlds`) or path to a .toml file"
    )
    run.add_argument(
        "--tracker",
        help="tracker name (default: servo; `aerial-vantage trackers` lists them and their "
        "parameters)",
    )
    run.add_argument(
        "--tracker-class",
        metavar="[NAME=]MODULE:CLASS",
        help="run a tracker class of your own (a class with from_params(context, params), "
        "importable from MODULE)",
    )
    run.add_argument("--steps", type=steps_arg, help="control steps (default: the world's `steps`)")
    run.add_argument(
        "--seed", type=seed_arg, default=0, help="seed of every random source (default 0)"
    )
    run.add_argument(
        "--dynamics",
        default="dynamic",
        choices=("dynamic", "point"),
        help="helicopter dynamics: forces on free bodies, or exactly v*dt (default dynamic)",
    )
    run.add_argument(
        "--lookout",
        type=finite_float,
        metavar="L",
        help="stealth2d: lookout distance L (m) from the stealth edges (default V * 0.5 s)",
    )
    run.add_argument(
        "--mobility",
        default="point",
        choices=("point", "diffdrive"),
        help="tracker base: holonomic point, or differential drive (default point)",
    )
    run.add_argument(
        "--param",
        action="append",
        metavar="[TRACKER.]KEY=VALUE",
        help="tracker parameter over the world file's (repeatable; `aerial-vantage trackers` "
        "lists them)",
    )
    run.add_argument(
        "--perception",
        action="append",
        metavar="KEY=VALUE",
        help="a [perception] key over the world files' (repeatable): target_filter=imm or "
        "kalman for a target filter; target_accel_sigma, target_predict_horizon, ...",
    )
    run.add_argument(
        "--set",
        action="append",
        metavar="TABLE.KEY=VALUE",
        help="a [sensor], [tracker], [perception] or [detector] key written into the world "
        "(repeatable; checked as in a world file): sensor.detector=oracle, "
        "detector.follow_in_part=true, detector.tracks.part_ratio=3, ...",
    )
    run.add_argument("--record", metavar="PATH.rrd", help="write a rerun recording")
    run.add_argument(
        "--record-detail",
        choices=("low", "full"),
        default="low",
        help="recording detail: low (default, small files) or full (denser laser points, "
        "danger zones of every likely plane, per-plane actions)",
    )
    run.add_argument(
        "--video",
        metavar="PATH.mp4|.gif",
        help="render a chase-camera video (headless: MUJOCO_GL=osmesa or egl)",
    )
    run.add_argument("--metrics", metavar="PATH.json", help="write the episode metrics as JSON")
    run.add_argument("--trajectory", metavar="PATH.csv", help="write the per-step records as CSV")
    run.add_argument("--quiet", action="store_true", help="no progress bar")
    run.set_defaults(func=cmd_run)

    insp = sub.add_parser(
        "inspect",
        help="one sweep from a pose: the occlusion planes perception finds",
        description="Place the tracker (and optionally the target), take one laser sweep "
        "and print the occlusion planes (B_e, O_v, n, r, p, kind), the range-surface "
        "coverage and the target estimate. --json writes describe_scene()'s keys "
        "(documented in aerial_vantage/perception/describe.py).",
    )
    insp.add_argument("world", help="bundled world name or path to a .toml file")
    insp.add_argument(
        "--pose",
        nargs=3,
        type=coordinate,
        required=True,
        metavar=("X", "Y", "Z"),
        help="tracker position (m)",
    )
    insp.add_argument(
        "--target", nargs=3, type=coordinate, metavar=("X", "Y", "Z"), help="target position (m)"
    )
    insp.add_argument("--planar", action="store_true", help="also build the planar slice")
    insp.add_argument("--seed", type=seed_arg, default=0, help="seed of the laser noise")
    insp.add_argument("--json", metavar="PATH.json", help="write the scene description as JSON")
    insp.add_argument("--record", metavar="PATH.rrd", help="write a one-frame rerun recording")
    insp.set_defaults(func=cmd_inspect)

    view = sub.add_parser(
        "view",
        help="open a recording in the rerun viewer",
        description="Open a .rrd recording in the rerun viewer (from rerun-sdk). What it "
        "recorded is in its recording properties (the viewer's recording panel, or --info).",
    )
    view.add_argument("recording", metavar="PATH.rrd", help="a recording written by `run --record`")
    view.add_argument(
        "--info",
        action="store_true",
        help="print what the recording is (world, tracker, seed, parameters, version, final "
        "metrics: its recording properties) instead of opening the viewer",
    )
    view.set_defaults(func=cmd_view)
