"""Shared helpers of the reproduction scripts: footprints in a top view, a result table."""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from aerial_vantage.world.geometry import box_corners, world_boxes  # noqa: E402

TRACKER_COLORS = {"vantage": "tab:green", "servo": "tab:orange", "sde": "tab:purple"}


def output_dir(value: str) -> Path:
    """argparse type of ``--out``: a directory, created (with its parents) if missing, so
    that no run is lost to a missing folder when its figure is saved at the end."""
    path = Path(value)
    if path.exists() and not path.is_dir():
        raise argparse.ArgumentTypeError(f"{value!r} is a file; expected a directory")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise argparse.ArgumentTypeError(f"cannot create directory {value!r}: {err}") from err
    return path


def draw_footprints(ax, world) -> None:
    """Buildings and walls of ``world`` as grey footprints in a top view."""
    boxes = world_boxes(world)
    for corners in box_corners(boxes):
        ax.fill(corners[:, 0], corners[:, 1], color="0.75", edgecolor="0.4", lw=0.8)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")


def table(results) -> str:
    """A plain-text table of episode metrics, one row per result."""
    head = (
        f"{'tracker':<9} {'steps':>5} {'visible %':>9} {'lost':>4} {'first loss':>10} "
        f"{'collisions':>10} {'max z (m)':>9}"
    )
    rows = [head, "-" * len(head)]
    for r in results:
        m = r.metrics
        first = "-" if m["first_loss_step"] is None else str(m["first_loss_step"])
        rows.append(
            f"{r.tracker:<9} {m['steps']:>5} {100 * m['visible_fraction']:>9.1f} "
            f"{m['times_lost']:>4} "
            f"{first:>10} {m['collisions']:>10} {m['max_tracker_altitude']:>9.1f}"
        )
    return "\n".join(rows)


def lost_spans(ax, result, color) -> None:
    """Shade the steps in which the target was not visible."""
    visible = result.array("visible")
    for k in np.flatnonzero(~visible):
        ax.axvspan(k - 0.5, k + 0.5, color=color, alpha=0.12, lw=0)


__all__ = ["TRACKER_COLORS", "draw_footprints", "lost_spans", "plt", "table"]
