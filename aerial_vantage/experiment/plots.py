"""Batch plots (matplotlib, Agg canvas: no display needed).

* :func:`plot_visible` — visible % per tracker per world: grouped bars (mean over seeds)
  with the sample standard deviation as error bars;
* :func:`plot_distribution` — the distribution of visible % over seeds per tracker: one box
  plot with every episode drawn as a point, per world (pooled over worlds when there are
  more than :data:`MAX_PANELS`, e.g. a batch of generated worlds).

Suite plots (from :mod:`aerial_vantage.experiment.suite_stats`):

* :func:`plot_paired` — per family, each episode's visible % of a tracker against the
  reference's, one panel per compared tracker, with the diagonal (above it = tracker better);
* :func:`plot_forest` — the paired mean differences with their CIs, one row per family x
  tracker, the pooled rows at the bottom, a vertical line at 0.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from aerial_vantage.experiment.summary import GroupSummary

if TYPE_CHECKING:
    from aerial_vantage.experiment.suite_stats import FamilyTrackerStats

MAX_PANELS = 6
"""Most worlds drawn as separate panels of the distribution plot."""
MAX_WIDTH_IN = 20.0
"""Widest figure (inches)."""


def _order(groups: Sequence[GroupSummary]) -> tuple[list[str], list[str]]:
    worlds = list(dict.fromkeys(g.world for g in groups))
    trackers = list(dict.fromkeys(g.tracker for g in groups))
    return worlds, trackers


def _save(fig: Figure, path: Path) -> Path:
    FigureCanvasAgg(fig)
    fig.savefig(path, dpi=110)
    return path


def plot_visible(groups: Sequence[GroupSummary], path: Path) -> Path:
    """Grouped bars of mean visible % (± sd) per world, one bar per tracker; returns ``path``."""
    worlds, trackers = _order(groups)
    by = {(g.world, g.tracker): g for g in groups}
    # About 0.9 in per world (more with more trackers), within a page-sized figure.
    fig_w = min(MAX_WIDTH_IN, max(6.0, 0.9 * len(worlds) * max(1, len(trackers)) ** 0.5 + 2))
    fig = Figure(figsize=(fig_w, 4.2), layout="constrained")
    ax = fig.add_subplot()
    x = np.arange(len(worlds))
    width = 0.8 / max(1, len(trackers))
    for k, tracker in enumerate(trackers):
        mean = [by[(w, tracker)].visible_pct.mean if (w, tracker) in by else np.nan for w in worlds]
        std = [by[(w, tracker)].visible_pct.std if (w, tracker) in by else np.nan for w in worlds]
        ax.bar(
            x + (k - (len(trackers) - 1) / 2) * width,
            mean,
            width,
            yerr=std,
            capsize=3,
            label=tracker,
        )
    many = len(worlds) > 4
    ax.set_xticks(
        x,
        worlds,
        rotation=(90 if len(worlds) > 20 else 45) if many else 0,
        ha="right" if many else "center",
        fontsize="small" if len(worlds) > 20 else None,
    )
    ax.set_ylim(0, 105)
    ax.set_ylabel("target visible (% of steps)")
    ax.set_title("Visible % per tracker per world (mean ± sd over seeds)")
    ax.legend(title="tracker", fontsize="small", loc="upper left", bbox_to_anchor=(1.0, 1.0))
    return _save(fig, path)


def plot_distribution(groups: Sequence[GroupSummary], path: Path) -> Path:
    """Box plots of visible % over seeds per tracker (a panel per world, or pooled)."""
    worlds, trackers = _order(groups)
    pooled = len(worlds) > MAX_PANELS
    panels = ["all worlds"] if pooled else worlds
    fig = Figure(
        figsize=(max(4.0, 1.2 * len(trackers) + 1.5) * len(panels) ** 0.8, 4.0),
        layout="constrained",
    )
    axes = fig.subplots(1, len(panels), squeeze=False, sharey=True)[0]
    rng = np.random.default_rng(0)
    for ax, panel in zip(axes, panels, strict=True):
        data = []
        for tracker in trackers:
            values = [
                v
                for g in groups
                if g.tracker == tracker and (pooled or g.world == panel)
                for v in g.visible_values
            ]
            data.append(values)
        ax.boxplot([d if d else [np.nan] for d in data], tick_labels=trackers, showfliers=False)
        for k, values in enumerate(data):
            # A fixed-seed horizontal jitter so that equal values stay visible as points.
            ax.plot(k + 1 + rng.uniform(-0.12, 0.12, len(values)), values, "o", ms=3, alpha=0.6)
        ax.set_title(panel if not pooled else f"all {len(worlds)} worlds")
        ax.set_ylim(-2, 102)
    axes[0].set_ylabel("target visible (% of steps)")
    fig.suptitle("Distribution of visible % over seeds (one point per episode)")
    return _save(fig, path)


def plot_paired(groups: Sequence[FamilyTrackerStats], path: Path, *, title: str) -> Path:
    """Per compared tracker of one family: each episode's (reference, tracker) visible %."""
    compared = [(g, g.paired) for g in groups if g.paired is not None]
    fig = Figure(figsize=(3.4 * len(compared) + 0.6, 3.8), layout="constrained")
    axes = fig.subplots(1, len(compared), squeeze=False, sharey=True)[0]
    for ax, (g, pr) in zip(axes, compared, strict=True):
        ax.plot([0, 100], [0, 100], color="0.6", lw=1, zorder=0)
        # Translucent points: identical episodes (often both at 100 %) show as darker dots.
        ax.plot(pr.reference_pct, pr.tracker_pct, "o", ms=5, alpha=0.5)
        ax.set_title(f"{g.tracker}  W/T/L {pr.wins}/{pr.ties}/{pr.losses}", fontsize="medium")
        ax.set_xlabel(f"{pr.reference} visible %")
        ax.set_xlim(-3, 103)
        ax.set_ylim(-3, 103)
        ax.set_aspect("equal")
    axes[0].set_ylabel("tracker visible %")
    fig.suptitle(f"{title}: episode by episode against the reference")
    return _save(fig, path)


def plot_forest(groups: Sequence[FamilyTrackerStats], path: Path) -> Path:
    """Forest plot of the paired differences (tracker - reference, pp) with their CIs."""
    from aerial_vantage.experiment.suite_stats import POOLED

    rows = [g for g in groups if g.paired is not None]
    rows = [g for g in rows if g.family != POOLED] + [g for g in rows if g.family == POOLED]
    fig = Figure(figsize=(7.0, 1.0 + 0.32 * len(rows)), layout="constrained")
    ax = fig.add_subplot()
    y = np.arange(len(rows))[::-1]
    d = [g.paired.diff_pp for g in rows if g.paired is not None]  # every row has one
    mean = np.array([e.mean for e in d])
    err = np.array([[e.mean - e.lo for e in d], [e.hi - e.mean for e in d]])
    pooled = np.array([g.family == POOLED for g in rows])
    for mask, color in ((~pooled, "C0"), (pooled, "C3")):
        if mask.any():
            ax.errorbar(mean[mask], y[mask], xerr=err[:, mask], fmt="o", color=color, capsize=3)
    ax.axvline(0.0, color="0.3", lw=1)
    ax.set_yticks(y, [f"{g.family} / {g.tracker} (n={e.n})" for g, e in zip(rows, d, strict=True)])
    ax.set_xlabel("visible %: tracker - reference (percentage points), mean and CI")
    ax.set_title("Paired differences against each family's reference")
    return _save(fig, path)
