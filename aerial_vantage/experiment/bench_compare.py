"""A bench run against a saved baseline: ``aerial-vantage bench --save PATH.json`` keeps a
run's results, ``--compare PATH.json`` reports each stage of a new run as a ratio to them.

The machine may be shared, and its speed drifts. Each run times a fixed reference workload
(:func:`aerial_vantage.experiment.bench.reference_workload`) beside its stages, so a stage's
ratio is given twice: as measured, and normalised by the two runs' reference workloads
(stage_now / reference_now) / (stage_base / reference_base). The normalised ratio is the one
that says whether the code got slower; a change made for speed quotes it for the stage it
moved.
"""

from __future__ import annotations

import json
import math
import statistics
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from aerial_vantage.errors import UserError

SLOWER = 1.15
"""A stage whose normalised ratio exceeds this is flagged as slower than the baseline."""


@dataclass(frozen=True)
class StageRatio:
    """One stage of a run against the same stage of the baseline."""

    stage: str
    baseline_ms: float
    now_ms: float
    ratio: float
    """now / baseline, as measured."""
    normalised: float
    """The ratio divided by the ratio of the two runs' reference workloads."""


def stage_times(results: Mapping[str, Any]) -> dict[str, float]:
    """Every timed stage of a bench run, by name, in ms (lower is faster)."""
    out: dict[str, float] = {}
    for backend, x in results.get("laser", {}).items():
        if isinstance(x, dict) and "sweep_ms" in x:
            out[f"laser {backend} sweep"] = float(x["sweep_ms"])
    p = results.get("perception")
    if isinstance(p, dict) and "ms_per_scan" in p:
        out["perception per scan"] = float(p["ms_per_scan"])
        if "detector_ms_per_scan" in p:
            out["detector per scan"] = float(p["detector_ms_per_scan"])
    for name, per_n in results.get("trackers", {}).items():
        if isinstance(per_n, dict):
            for n, ms in per_n.items():
                out[f"tracker {name} {n} planes"] = float(ms)
    for name, x in results.get("control", {}).items():
        if isinstance(x, dict):
            for part in ("sense", "perceive", "plan", "step"):
                if f"{part}_ms" in x:
                    out[f"control {name} {part}"] = float(x[f"{part}_ms"])
    scaling = results.get("city_scaling", {})
    for backend, rows in scaling.items():
        if backend != "auto" and isinstance(rows, list):
            for row in rows:
                if isinstance(row, dict) and "sweep_ms" in row:
                    out[f"city {backend} {row['buildings']} buildings sweep"] = float(
                        row["sweep_ms"]
                    )
    rec = results.get("recording")
    if isinstance(rec, dict) and "extra_ms_per_step" in rec:
        out["recording extra per step"] = float(rec["extra_ms_per_step"])
    return out


def reference_of(results: Mapping[str, Any]) -> float:
    """The run's reference workload (ms): the median of its timings (start, before the
    control step, end)."""
    ref = results.get("machine", {}).get("reference_ms", {})
    times = [ref.get("start"), ref.get("end"), results.get("control", {}).get("reference_ms")]
    finite = [float(t) for t in times if isinstance(t, int | float) and math.isfinite(t) and t > 0]
    if not finite:
        raise ValueError("the bench results hold no reference workload time")
    return statistics.median(finite)


def compare(now: Mapping[str, Any], baseline: Mapping[str, Any]) -> list[StageRatio]:
    """Each stage the two runs share, as :class:`StageRatio`, in the run's order."""
    machine = reference_of(now) / reference_of(baseline)
    base = stage_times(baseline)
    rows = []
    for stage, ms in stage_times(now).items():
        if stage in base and base[stage] > 0:
            ratio = ms / base[stage]
            rows.append(StageRatio(stage, base[stage], ms, ratio, ratio / machine))
    return rows


def load_baseline(path: str | Path) -> dict[str, Any]:
    """A saved bench run (``--save``), checked before anything is timed."""
    p = Path(path)
    what = "the JSON a `bench --save` wrote"
    if not p.is_file():
        raise UserError(f"--compare: {str(p)!r} is not a file; expected {what}")
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise UserError(f"--compare: {p}: not valid JSON ({exc}); expected {what}") from None
    if not isinstance(data, dict) or not stage_times(data):
        raise UserError(f"--compare: {p}: holds no bench stages; expected {what}")
    try:
        reference_of(data)
    except ValueError:
        raise UserError(
            f"--compare: {p}: holds no reference workload time; expected {what}"
        ) from None
    return data


def settings_differ(now: Mapping[str, Any], baseline: Mapping[str, Any]) -> list[str]:
    """The settings of the two runs that differ (their stages are then not comparable one
    for one: a ``--quick`` run against a full one, another world)."""
    a, b = now.get("settings", {}), baseline.get("settings", {})

    def plain(value: Any) -> Any:  # a saved run's tuples come back from JSON as lists
        return list(value) if isinstance(value, tuple) else value

    keys = sorted(set(a) | set(b))
    out = [f"{k} {b.get(k)!r} -> {a.get(k)!r}" for k in keys if plain(a.get(k)) != plain(b.get(k))]
    if now.get("world") != baseline.get("world"):
        out.append(f"world {baseline.get('world')!r} -> {now.get('world')!r}")
    return out


def format_comparison(
    rows: list[StageRatio], now: Mapping[str, Any], baseline: Mapping[str, Any], source: str
) -> str:
    """The comparison as a table: stage, baseline ms, now ms, ratio, normalised ratio."""
    head = [
        f"against {source} ({baseline.get('machine', {}).get('cpu', '?')}); reference "
        f"workload {reference_of(baseline):.3f} ms then, {reference_of(now):.3f} ms now",
    ]
    differ = settings_differ(now, baseline)
    if differ:
        head.append("WARNING: the runs' settings differ: " + "; ".join(differ))
    width = max((len(r.stage) for r in rows), default=5)
    lines = [f"{'stage':<{width}}  {'base ms':>9}  {'now ms':>9}  {'ratio':>6}  {'normalised':>10}"]
    for r in rows:
        flag = "  slower" if r.normalised > SLOWER else ""
        lines.append(
            f"{r.stage:<{width}}  {r.baseline_ms:9.3f}  {r.now_ms:9.3f}  {r.ratio:6.2f}  "
            f"{r.normalised:10.2f}{flag}"
        )
    slower = sum(r.normalised > SLOWER for r in rows)
    tail = f"{slower} of {len(rows)} stages slower than {SLOWER:g}x the baseline (normalised)"
    return "\n".join([*head, *lines, tail])
