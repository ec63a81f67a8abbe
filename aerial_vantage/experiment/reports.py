"""Summaries and their plots written into an output directory (:mod:`.layout`): the batch's
``summary.md`` (:mod:`.summary`) and ``paired.md`` / ``paired.csv``, a suite's ``summary.md`` /
``summary.csv`` (:mod:`.suite_stats`), with the PNGs of :mod:`.plots`. The statistics modules
compute and format; this one puts them on disk, so that they need not import the plots."""

from __future__ import annotations

import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from aerial_vantage.experiment.layout import (
    FOREST_PNG_NAME,
    PAIRED_CSV,
    PAIRED_MD,
    RECORDINGS_DIR_NAME,
    SUMMARY_CSV_NAME,
    SUMMARY_NAME,
    episode_stem,
)
from aerial_vantage.experiment.plots import (
    plot_distribution,
    plot_forest,
    plot_paired,
    plot_visible,
)
from aerial_vantage.experiment.suite_stats import SuiteSummary, summarise_suite
from aerial_vantage.experiment.suite_tables import csv_text
from aerial_vantage.experiment.suite_tables import format_table as suite_table
from aerial_vantage.experiment.suite_tables import markdown as suite_markdown
from aerial_vantage.experiment.summary import GroupSummary, format_table
from aerial_vantage.experiment.summary import markdown as batch_markdown


def safe_name(name: str) -> str:
    """``name`` with every run of characters other than letters, digits, ``_.-`` as ``_``
    (a family's PNG file name)."""
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name)


def write_outputs(
    groups: Sequence[GroupSummary],
    rows: Sequence[dict[str, Any]],
    out: Path,
    *,
    command: str | None = None,
    plots: bool = True,
) -> str:
    """Write ``out/summary.md`` (and the PNG plots); return the terminal table."""
    recordings = []
    for r in rows:
        path = f"{RECORDINGS_DIR_NAME}/{episode_stem(r['world'], r['tracker'], r['seed'])}.rrd"
        if (Path(out) / path).is_file():
            recordings.append((r, path))

    paths: list[str] = []
    if plots and any(g.visible_values for g in groups):
        paths = [
            str(plot_visible(groups, Path(out) / "visible.png")),
            str(plot_distribution(groups, Path(out) / "visible_distribution.png")),
        ]
    (Path(out) / SUMMARY_NAME).write_text(
        batch_markdown(groups, rows, command=command, plots=paths, recordings=recordings),
        encoding="utf-8",
    )
    return format_table(groups)


def write_suite_outputs(
    summary: SuiteSummary,
    rows: Sequence[dict[str, Any]],
    out_dir: Path,
    *,
    title: str,
    command: str | None = None,
    plots: bool = True,
    md_name: str = SUMMARY_NAME,
    csv_name: str = SUMMARY_CSV_NAME,
) -> str:
    """Write ``summary.md``, ``summary.csv`` (or ``md_name``, ``csv_name``) and (``plots``) the
    PNGs into ``out_dir``.

    The PNGs: ``paired_<family>.png`` per family with paired episodes (each episode's
    tracker vs reference visible %, a panel per tracker) and ``paired_differences.png``
    (a forest plot of the paired differences). Returns the markdown text.
    """
    out = Path(out_dir)
    names: list[str] = []
    if plots and any(g.paired for g in summary.groups):
        for family in summary.families:
            if any(g.paired for g in summary.family(family)):
                path = out / f"paired_{safe_name(family)}.png"
                names.append(plot_paired(summary.family(family), path, title=family).name)
        names.append(plot_forest(summary.groups, out / FOREST_PNG_NAME).name)
    text = suite_markdown(summary, rows, title=title, command=command, plots=names)
    (out / md_name).write_text(text, encoding="utf-8")
    (out / csv_name).write_text(csv_text(summary), encoding="utf-8")
    return text


def write_paired(
    rows: Sequence[dict[str, Any]],
    reference: str,
    out: Path,
    *,
    command: str | None = None,
    plots: bool = True,
) -> str:
    """The suite's paired statistics for a batch (each world a family, every tracker against
    ``reference``), in ``DIR/paired.md`` and ``DIR/paired.csv``; returns the terminal table."""
    by_world = [{**r, "family": r["world"]} for r in rows]
    summary = summarise_suite(by_world, {str(r["world"]): reference for r in rows})
    write_suite_outputs(
        summary,
        by_world,
        out,
        title=f"batch: paired against {reference}",
        command=command,
        plots=plots,
        md_name=PAIRED_MD,
        csv_name=PAIRED_CSV,
    )
    return suite_table(summary)
