"""Suite statistics as text: the terminal table, ``summary.md`` and ``summary.csv`` of a
:class:`~aerial_vantage.experiment.suite_stats.SuiteSummary`.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Sequence
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from aerial_vantage.experiment.suite_stats import (
    LOCK_SECONDS,
    POOLED,
    Estimate,
    FamilyTrackerStats,
    SuiteSummary,
)
from aerial_vantage.experiment.summary import fixed_width


def _num(x: float | None, fmt: str = "{:.1f}") -> str:
    return "-" if x is None or not math.isfinite(x) else fmt.format(x)


def _ci(e: Estimate, sign: str = "") -> str:
    if e.n == 0:
        return "-"
    f = "{:" + sign + ".1f}"
    return f"{f.format(e.mean)} [{f.format(e.lo)}, {f.format(e.hi)}]"


def _p(p: float) -> str:
    return _num(p, "{:.2g}")


def _compact(g: FamilyTrackerStats) -> list[str]:
    pr = g.paired
    return [
        g.family,
        g.tracker,
        str(g.n_ok),
        _ci(g.visible_pct),
        _ci(pr.diff_pp, "+") if pr else "-",
        f"{pr.wins}/{pr.ties}/{pr.losses}" if pr else "-",
        _p(pr.p) if pr else "-",
    ]


def format_table(summary: SuiteSummary) -> str:
    """A compact fixed-width table for the terminal: n, visible % [CI], Δ vs ref, W/T/L, p."""
    pct = f"{100 * summary.confidence:g} %"
    head = ["family", "tracker", "n", f"visible % [{pct} CI]", "Δ vs ref pp", "W/T/L", "p"]
    return fixed_width([head] + [_compact(g) for g in summary.groups])


MD_HEADERS = (
    "tracker", "n ok (failed)", "visible % [CI]", "Δ vs ref pp [CI]", "W/T/L", "p",
    "lost: blocked / range / FoV %", "reacquire s (median)", "unrecovered",
    "collisions (episodes)", "near misses", "exposed steps", "detection recall / precision",
    "missed: few returns / no candidate / not taken %",
    f"locks > {LOCK_SECONDS:g} s: any / on a mover (longest s)", "step ms",
)  # fmt: skip


def _miss_shares(g: FamilyTrackerStats) -> str:
    """The detector's misses by why, % of the missed steps ("-" without a miss)."""
    counts = [
        c
        for c in (g.missed_few_returns_steps, g.missed_no_candidate_steps, g.missed_not_taken_steps)
        if c is not None
    ]
    total = sum(counts)
    if len(counts) < 3 or not total:
        return "-"
    return " / ".join(f"{100 * c / total:.0f}" for c in counts)


def _locks(g: FamilyTrackerStats) -> str:
    """The episodes with a lock over :data:`LOCK_SECONDS`, on any wrong object and on a
    mover, each with the longest lock (s): "2 (2.4) / 1 (2.4)"; "-" when not reported."""
    if g.locks is None or g.mover_locks is None:
        return "-"
    return " / ".join(
        f"{n} ({_num(longest, '{:.1f}')})"
        for n, longest in ((g.locks, g.longest_lock_s), (g.mover_locks, g.longest_mover_lock_s))
    )


def _md_cells(g: FamilyTrackerStats) -> list[str]:
    shares = (g.lost_blocked_pct, g.lost_range_pct, g.lost_fov_pct)
    pooled_ref = g.family == POOLED and g.paired is not None
    return [
        f"{g.tracker} (vs {g.paired.reference})" if pooled_ref and g.paired else g.tracker,
        f"{g.n_ok} ({g.n_failed})",
        *_compact(g)[3:],
        "-" if not math.isfinite(shares[0]) else " / ".join(_num(s, "{:.0f}") for s in shares),
        _num(g.reacquire_median_s, "{:.2f}"),
        _num(g.unrecovered_losses, "{:d}"),
        f"{g.collisions} ({g.collision_episodes})",
        _num(g.near_misses, "{:d}"),
        _num(g.exposed_steps_mean),
        " / ".join(_num(x, "{:.3f}") for x in (g.detection_recall_mean, g.detection_precision_mean))
        if math.isfinite(g.detection_recall_mean)
        else "-",
        _miss_shares(g),
        _locks(g),
        _num(g.step_ms_median, "{:.2f}"),
    ]


def markdown(
    summary: SuiteSummary,
    rows: Sequence[dict[str, Any]],
    *,
    title: str,
    command: str | None = None,
    plots: Sequence[str] = (),
) -> str:
    """``summary.md``: header (command, date), one table per family, the pooled table,
    the failed episodes and the plots (paths relative to the summary)."""
    pct = f"{100 * summary.confidence:g} %"
    latest = {(r["family"], r["world"], r["tracker"], r["seed"]): r for r in rows}
    lines = [f"# {title}", ""]
    if command:
        lines += ["```", command, "```", ""]
    lines += [
        f"Generated {datetime.now(UTC):%Y-%m-%d %H:%M} UTC. {len(latest)} episodes, "
        f"{summary.n_failed} failed (left out of the statistics).",
        "",
        f"Intervals are {pct} bootstrap CIs of the mean (BCa). Δ is tracker - reference visible "
        "% in percentage points, paired by (world, seed) within the family; W/T/L counts the "
        "episodes with more / equal / fewer visible steps than the reference; p is the "
        "two-sided Wilcoxon signed-rank test (ties split between the signs). Loss reasons are "
        "shares of the not-visible steps; the detector's misses (the recall's), shares of "
        "the steps it missed a target the geom labels see.",
    ]
    sep = "|" + "|".join(["---"] + ["---:"] * (len(MD_HEADERS) - 1)) + "|"
    for family in (*summary.families, POOLED):
        ref = summary.reference.get(family)
        name = "Pooled over all families" if family == POOLED else family
        lines += ["", f"## {name}" + (f" (reference: {ref})" if ref else ""), ""]
        lines += ["| " + " | ".join(MD_HEADERS) + " |", sep]
        lines += ["| " + " | ".join(_md_cells(g)) + " |" for g in summary.family(family)]
    failed = [r for r in latest.values() if r["status"] != "ok"]  # not those rerun since
    if failed:
        lines += ["", "## Failed episodes", ""]
        lines += [
            f"- {r['family']} / {r['world']} / {r['tracker']} / seed {r['seed']}: "
            f"{r.get('error') or r['status']}"
            for r in failed[:50]
        ]
        if len(failed) > 50:
            lines.append(f"- ... and {len(failed) - 50} more (see results.csv)")
    if plots:
        lines += ["", "## Plots", ""] + [f"![{Path(p).stem}]({p})" for p in plots]
    return "\n".join(lines) + "\n"


CSV_COLUMNS = (
    "family", "tracker", "reference", "n_ok", "n_failed",
    "visible_pct_mean", "visible_pct_lo", "visible_pct_hi",
    "n_pairs", "diff_pp_mean", "diff_pp_lo", "diff_pp_hi", "wins", "ties", "losses", "wilcoxon_p",
    "lost_blocked_pct", "lost_range_pct", "lost_fov_pct",
    "reacquire_median_s", "recovered_losses", "unrecovered_losses",
    "collisions", "collision_episodes", "near_misses",
    "exposed_steps_mean", "min_separation", "step_ms_median",
    "detection_recall_mean", "detection_precision_mean", "false_track_steps",
    "missed_few_returns_steps", "missed_no_candidate_steps", "missed_not_taken_steps",
    "locks", "longest_lock_s", "mover_locks", "longest_mover_lock_s",
)  # fmt: skip
"""Columns of ``summary.csv``: one row per family x tracker, pooled rows last."""


def csv_text(summary: SuiteSummary) -> str:
    """``summary.csv``: every number (floats exact; empty cell = not available)."""
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(CSV_COLUMNS)
    for g in summary.groups:
        pr, e = g.paired, g.visible_pct
        d = pr.diff_pp if pr else None
        values = {
            **{k: getattr(g, k, None) for k in CSV_COLUMNS},
            **{k: getattr(pr, k, None) for k in ("wins", "ties", "losses")},
            "reference": pr.reference if pr else summary.reference.get(g.family),
            "visible_pct_mean": e.mean, "visible_pct_lo": e.lo, "visible_pct_hi": e.hi,
            **{f"diff_pp_{k}": getattr(d, k, None) for k in ("mean", "lo", "hi")},
            "n_pairs": getattr(d, "n", None),
            "wilcoxon_p": getattr(pr, "p", None),
        }  # fmt: skip
        writer.writerow(_cell(values[k]) for k in CSV_COLUMNS)
    return out.getvalue()


def _cell(v: Any) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return ""
    return repr(v) if isinstance(v, float) else str(v)
