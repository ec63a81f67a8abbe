"""Chapter-3 tables (3.1, 3.2): runs, the thesis' table form and top views."""

from __future__ import annotations

import dataclasses
from pathlib import Path

from _plotting import TRACKER_COLORS, draw_footprints, plt

TRACKER_COLORS = {
    **TRACKER_COLORS,
    "vantage2d": "tab:green",
    "sde2d": "tab:purple",
    "servo2d": "tab:orange",
}


def as_the_thesis_ran(world):
    """``world`` with the target known exactly (``[sensor] detector = "oracle"``), as in the
    thesis' chapter-3 simulations: "the problem of reliable target identification is
    bypassed as the simulator can be queried for the exact position of the target" (sec.
    3.8). The range-only detector, the default, is measured on the suites."""
    return dataclasses.replace(world, sensor=dataclasses.replace(world.sensor, detector="oracle"))


def cell(result) -> str:
    """'visible (%)' and 'times lost (loss lengths)' of one run, as the thesis prints them."""
    m = result.metrics
    lengths = ", ".join(str(x) for x in m["loss_lengths"])
    lost = f"{m['times_lost']}" + (f" ({lengths})" if lengths else "")
    return f"{m['visible_steps']} ({100 * m['visible_fraction']:.0f}%) | {lost}"


def print_table(title: str, rows: list[tuple[str, int, dict]], trackers: list[str]) -> None:
    """rows: (label, target steps, {tracker: result})."""
    print(title)
    head = (
        "| Environment | Target steps | "
        + " | ".join(f"{t} visible | {t} lost (lengths)" for t in trackers)
        + " |"
    )
    print(head)
    print("|" + "---|" * (2 + 2 * len(trackers)))
    for label, steps, results in rows:
        print(f"| {label} | {steps} | " + " | ".join(cell(results[t]) for t in trackers) + " |")


def top_view(world, results: dict, out: Path, title: str) -> None:
    """One top view per run: the target's path and each tracker's, lost steps marked."""
    fig, axes = plt.subplots(1, len(results), figsize=(6 * len(results), 5), squeeze=False)
    for ax, (name, r) in zip(axes[0], results.items(), strict=True):
        draw_footprints(ax, world)
        tg, tr = r.array("target_pos"), r.array("tracker_pos")
        ax.plot(tg[:, 0], tg[:, 1], "kx", ms=2, label="target")
        ax.plot(
            tr[:, 0],
            tr[:, 1],
            "o",
            mfc="none",
            color=TRACKER_COLORS.get(name, "tab:blue"),
            ms=3,
            label=name,
        )
        lost = ~r.array("visible")
        ax.plot(tr[lost, 0], tr[lost, 1], "o", color="c", ms=3, label="target lost")
        ax.set_title(f"{title}: {name} ({100 * r.metrics['visible_fraction']:.0f}% visible)")
        ax.legend(fontsize=7, loc="best")
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    plt.close(fig)
