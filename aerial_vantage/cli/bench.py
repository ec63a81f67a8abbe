"""``aerial-vantage bench``: the command line of :mod:`aerial_vantage.experiment.bench`, and
its results as a table for people."""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

from aerial_vantage.errors import UserError
from aerial_vantage.experiment.bench import (
    _BACKEND_ORDER,
    CITY_BLOCKS,
    CONTROL_TRACKERS,
    QUICK,
    BenchSettings,
    run_bench,
)


def _fmt(x: float, digits: int = 2) -> str:
    return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.{digits}f}"


def format_results(r: dict[str, Any]) -> str:
    """The results as a table for people: section, measurement, value."""
    rows: list[tuple[str, str, str]] = []
    w = r["world"]
    laser = r["laser"]
    for b in _BACKEND_ORDER:
        if b in laser:
            x = laser[b]
            rows.append(
                (
                    "laser",
                    f"{b} on {w} ({x['rays']:,} rays)",
                    f"{_fmt(x['mrays_per_s'])} Mrays/s ({_fmt(x['sweep_ms'])} ms/sweep)",
                )
            )
    rows.append(("laser", f"auto backend on {w}", laser["auto_backend"]))
    p = r["perception"]
    rows.append(
        (
            "perception",
            f"ms per scan ({p['scans']} scans, median {p['planes_median']:.0f} planes)",
            _fmt(p["ms_per_scan"]),
        )
    )
    if "detector_ms_per_scan" in p:
        rows.append(
            (
                "perception",
                "cluster detector ms per scan (same scans)",
                _fmt(p["detector_ms_per_scan"]),
            )
        )
    for name, per_n in r["trackers"].items():
        if isinstance(per_n, str):
            rows.append(("tracker", name, per_n))
            continue
        text = ", ".join(f"{n} planes {_fmt(ms, 3)}" for n, ms in per_n.items())
        rows.append(("tracker", f"{name} ms per step", text))
    c = r["control"]
    for name in CONTROL_TRACKERS:
        x = c.get(name)
        if not isinstance(x, dict):
            rows.append(("control step", name, str(x)))
            continue
        runs = x.get("run_step_ms", [])
        per_run = f" (runs: {', '.join(_fmt(m) for m in runs)})" if len(runs) > 1 else ""
        rows.append(
            (
                "control step",
                f"{name} on {w} (sense+perceive+plan ms)",
                f"{_fmt(x['step_ms'])} = {_fmt(x['sense_ms'])} + {_fmt(x['perceive_ms'])} + "
                f"{_fmt(x['plan_ms'], 3)}{per_run}",
            )
        )
    if "ratio_vantage_servo" in c:
        rows.append(("control step", "ratio vantage / servo", _fmt(c["ratio_vantage_servo"])))
    for name in CONTROL_TRACKERS:
        x = c.get(name)
        if isinstance(x, dict):
            rows.append(
                (
                    "episode",
                    f"{name} real-time factor ({x['steps']} steps)",
                    f"{_fmt(x['real_time_factor'])}x",
                )
            )
    sc = r["city_scaling"]
    for b in _BACKEND_ORDER:
        if b in sc:
            text = ", ".join(f"{x['buildings']}: {_fmt(x['sweep_ms'])} ms" for x in sc[b])
            rows.append(("city size", f"{b} sweep", text))
            rows.append(
                (
                    "city size",
                    f"{b} cost largest / smallest",
                    f"{_fmt(sc[f'{b}_ratio_largest_smallest'])}x",
                )
            )
    rows.append(("city size", "auto backend", ", ".join(sc["auto"])))
    if "auto_sweep_ms" in sc:
        text = ", ".join(
            f"{x['buildings']}: {_fmt(ms)} ms"
            for x, ms in zip(sc["prism"], sc["auto_sweep_ms"], strict=True)
        )
        rows.append(("city size", "auto sweep", text))
        rows.append(
            (
                "city size",
                "auto cost largest / smallest",
                f"{_fmt(sc['auto_ratio_largest_smallest'])}x",
            )
        )
    rec = r.get("recording")
    if rec:
        rows.append(
            (
                "recording",
                f"vantage --record, low detail ({rec['steps']} steps)",
                f"+{_fmt(rec['extra_ms_per_step'])} ms per step "
                f"({_fmt(rec['ratio_recorded_plain'])}x the plain episode, "
                f"{rec['bytes_per_step'] / 1e3:.0f} kB per step)",
            )
        )
    m = r["machine"]
    ref = m.get("reference_ms")
    if ref:
        before_control = c.get("reference_ms")
        rows.append(
            (
                "machine",
                "reference workload ms (start / before control / end)"
                if before_control is not None
                else "reference workload ms (start / end)",
                f"{_fmt(ref['start'], 3)} / "
                + (f"{_fmt(before_control, 3)} / " if before_control is not None else "")
                + f"{_fmt(ref['end'], 3)}",
            )
        )
    head = (
        f"aerial-vantage bench{' --quick' if r['settings']['quick'] else ''}: {m['cpu']}, "
        f"{m['usable_cores']} cores, "
        f"load {_fmt(m['load_average'][0]) if m['load_average'] else '-'}; "
        f"python {m['python']}, numpy {m['numpy']}, mujoco {m['mujoco']}, "
        f"numba {m.get('numba')}, embreex {m['embreex']}"
    )
    widths = [max(len(row[k]) for row in rows) for k in range(2)]
    body = [f"{a:<{widths[0]}}  {b:<{widths[1]}}  {c_}" for a, b, c_ in rows]
    return "\n".join([head, *body, f"(medians; {r['total_s']:.0f} s in all)"])


def cmd_bench(args: argparse.Namespace) -> int:
    """``aerial-vantage bench``."""
    from aerial_vantage.experiment.bench_compare import compare, format_comparison, load_baseline

    json_path = None
    if args.json is not None:
        json_path = Path(args.json)
        if json_path.suffix.lower() != ".json":
            raise UserError(f"--save: expected a path ending in .json, got {args.json!r}")
        if not json_path.parent.exists():
            raise UserError(f"--save: directory {str(json_path.parent)!r} does not exist")
    baseline = load_baseline(args.compare) if args.compare is not None else None
    settings = QUICK if args.quick else BenchSettings()
    if args.repeats is not None:
        settings = replace(settings, repeats=args.repeats, city_repeats=args.repeats)
    settings = replace(settings, world=args.world)
    if args.city_blocks is not None:
        settings = replace(settings, city_blocks=args.city_blocks)
    from aerial_vantage.world.world_file import load_world

    load_world(settings.world)
    results = run_bench(settings, log=lambda line: print(line, file=sys.stderr, flush=True))
    print(format_results(results))
    if json_path is not None:
        json_path.write_text(json.dumps(results, indent=2) + "\n", encoding="utf-8")
    if baseline is not None:
        print()
        print(format_comparison(compare(results, baseline), results, baseline, args.compare))
    return 0


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if value <= 0:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
    return value


def _block_counts(text: str) -> tuple[int, ...]:
    """argparse type of ``--city-blocks``: comma-separated positive integers, sorted."""
    parts = [p.strip() for p in text.split(",")]
    if not all(p.isdigit() and int(p) > 0 for p in parts):
        raise argparse.ArgumentTypeError(
            f"expected comma-separated positive integers (blocks per side), got {text!r}"
        )
    return tuple(sorted({int(p) for p in parts}))


def register(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add the ``bench`` sub-command."""
    p = subparsers.add_parser(
        "bench",
        help="time every stage of the control loop on this machine",
        description="Laser rays/s per backend, perception ms per scan, tracker ms against the "
        "number of planes, the full control step of vantage and servo, the episode real-time "
        "factor, and the laser's cost as the city grows. Prints medians as a table.",
    )
    p.add_argument(
        "--save",
        "--json",
        dest="json",
        metavar="PATH.json",
        help="also write the results and machine details as JSON (a baseline for --compare)",
    )
    p.add_argument(
        "--compare",
        metavar="PATH.json",
        help="report each stage as a ratio to a saved run (benchmarks/baseline.json), also "
        "normalised by the reference workload both runs timed",
    )
    p.add_argument(
        "--quick", action="store_true", help="few repeats and short episodes (seconds, noisy)"
    )
    p.add_argument("--repeats", type=_positive_int, help="timed repetitions per measurement")
    p.add_argument("--world", default="urban_blocks", help="benchmark world (default urban_blocks)")
    p.add_argument(
        "--city-blocks",
        type=_block_counts,
        metavar="N,N,...",
        help="blocks per side of the generated cities the laser is timed on (N x N "
        f"buildings; default {','.join(map(str, CITY_BLOCKS))}: 100, 1,024 and 3,025)",
    )
    p.set_defaults(func=cmd_bench)
    return p
