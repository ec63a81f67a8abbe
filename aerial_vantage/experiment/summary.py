"""Batch summaries: per world x tracker, the mean and spread over seeds of the episode metrics.

Summarised per group (successful episodes only; failures are counted):

* visible % — ``100 * visible_fraction``;
* times lost — ``times_lost``;
* collisions — ``collisions``;
* step ms — ``step_ms_median`` (sensing + perception + planning per control step).

Spread is the sample standard deviation over seeds (0 for a single seed), with the minimum
and maximum. Functions: :func:`spread`, :func:`summarise`, :func:`format_table`,
:func:`markdown`; :func:`~aerial_vantage.experiment.reports.write_outputs` writes
``summary.md`` and its plots.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

SUMMARY_METRICS = (
    ("visible_pct", "visible %", "{:.1f}"),
    ("times_lost", "times lost", "{:.2f}"),
    ("collisions", "collisions", "{:.2f}"),
    ("step_ms", "step ms", "{:.2f}"),
)
"""(field of :class:`GroupSummary`, column title, number format)."""


@dataclass(frozen=True)
class Spread:
    """Mean and spread of one metric over the seeds of a group."""

    mean: float
    std: float
    """Sample standard deviation (ddof = 1; 0 for one value; NaN for none)."""
    lo: float
    hi: float
    n: int

    def text(self, fmt: str = "{:.2f}") -> str:
        """``"mean ± std"`` (``"-"`` when there are no values)."""
        if self.n == 0:
            return "-"
        return f"{fmt.format(self.mean)} ± {fmt.format(self.std)}"


def spread(values: Iterable[Any]) -> Spread:
    """:class:`Spread` of the finite numbers in ``values`` (None and NaN are left out)."""
    x = np.array([float(v) for v in values if v is not None], dtype=np.float64)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return Spread(math.nan, math.nan, math.nan, math.nan, 0)
    std = float(np.std(x, ddof=1)) if x.size > 1 else 0.0
    return Spread(float(x.mean()), std, float(x.min()), float(x.max()), int(x.size))


@dataclass(frozen=True)
class GroupSummary:
    """One world x tracker of a batch."""

    world: str
    tracker: str
    episodes: int
    """Episodes with a row (ok + errors)."""
    errors: int
    visible_pct: Spread
    times_lost: Spread
    collisions: Spread
    step_ms: Spread
    visible_values: tuple[float, ...] = ()
    """Visible % of each successful episode, by seed (for the distribution plot)."""


def summarise(rows: Sequence[dict[str, Any]]) -> list[GroupSummary]:
    """Group result rows by (world, tracker), in order of first appearance."""
    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for row in rows:
        groups.setdefault((str(row["world"]), str(row["tracker"])), []).append(row)
    out = []
    for (world, tracker), members in groups.items():
        ok = sorted((r for r in members if r["status"] == "ok"), key=lambda r: int(r["seed"]))
        visible = [100.0 * float(r["visible_fraction"]) for r in ok]
        out.append(
            GroupSummary(
                world=world,
                tracker=tracker,
                episodes=len(members),
                errors=len(members) - len(ok),
                visible_pct=spread(visible),
                times_lost=spread(r["times_lost"] for r in ok),
                collisions=spread(r["collisions"] for r in ok),
                step_ms=spread(r["step_ms_median"] for r in ok),
                visible_values=tuple(visible),
            )
        )
    return out


def _cells(g: GroupSummary) -> list[str]:
    return [g.world, g.tracker, f"{g.episodes - g.errors}/{g.episodes}"] + [
        getattr(g, key).text(fmt) for key, _, fmt in SUMMARY_METRICS
    ]


def _headers() -> list[str]:
    return ["world", "tracker", "ok"] + [f"{title} (mean ± sd)" for _, title, _ in SUMMARY_METRICS]


def fixed_width(rows: Sequence[Sequence[str]]) -> str:
    """``rows`` (the header first) as a fixed-width text table: the first two columns (the
    names) left-aligned, the rest right-aligned, a rule under the header."""
    widths = [max(len(r[k]) for r in rows) for k in range(len(rows[0]))]
    lines = [
        "  ".join(
            c.ljust(w) if k < 2 else c.rjust(w)
            for k, (c, w) in enumerate(zip(r, widths, strict=True))
        )
        for r in rows
    ]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def format_table(groups: Sequence[GroupSummary]) -> str:
    """A fixed-width text table for the terminal."""
    return fixed_width([_headers()] + [_cells(g) for g in groups])


def markdown(
    groups: Sequence[GroupSummary],
    rows: Sequence[dict[str, Any]],
    *,
    command: str | None = None,
    plots: Sequence[str] = (),
    recordings: Sequence[tuple[dict[str, Any], str]] = (),
) -> str:
    """``summary.md``: the command, the table, the failed episodes, the recordings kept
    (``(row, path relative to the batch directory)``) and the plots."""
    lines = ["# Batch summary", ""]
    if command:
        lines += ["```", command, "```", ""]
    n_err = sum(1 for r in rows if r["status"] != "ok")
    lines += [
        f"{len(rows)} episodes, {n_err} failed. Spread is the sample standard deviation "
        "over seeds; failed episodes are left out of the statistics.",
        "",
    ]
    header = _headers()
    lines.append("| " + " | ".join(header) + " |")
    lines.append("|" + "|".join(["---"] * 2 + ["---:"] * (len(header) - 2)) + "|")
    lines += ["| " + " | ".join(_cells(g)) + " |" for g in groups]
    failed = [r for r in rows if r["status"] != "ok"]
    if failed:
        lines += ["", "## Failed episodes", ""]
        lines += [
            f"- {r['world']} / {r['tracker']} / seed {r['seed']}: {r['error']}" for r in failed[:50]
        ]
        if len(failed) > 50:
            lines.append(f"- ... and {len(failed) - 50} more (see results.csv)")
    if recordings:
        lines += [
            "",
            "## Recordings",
            "",
            "Open one with `rerun PATH` or `aerial-vantage view PATH`.",
            "",
        ]
        for r, path in recordings[:50]:
            how = (
                f"failed: {r['error']}"
                if r["status"] != "ok"
                else f"visible {100 * float(r['visible_fraction']):.1f} %, lost {r['times_lost']}x"
            )
            lines.append(
                f"- [{path}]({path}): {r['world']} / {r['tracker']} / seed {r['seed']}, {how}"
            )
        if len(recordings) > 50:
            lines.append(f"- ... and {len(recordings) - 50} more in recordings/")
    if plots:
        lines += ["", "## Plots", ""] + [f"![{Path(p).stem}]({Path(p).name})" for p in plots]
    return "\n".join(lines) + "\n"
