"""Reproduce thesis Table 4.1 (chapter 4, the 2-D stealth tracker) in simulation.

Runs ``stealth2d`` on the bundled planar worlds of figs. 4.6-4.8 — corridor, forest and the
zigzag with a large and a small lookout distance L (sec. 4.3.2) — and prints the table's
columns (total steps, steps the target is visible, times lost and regained) beside the
thesis' numbers, plus stealth measures the thesis only shows in its figures, both from ground
truth (``aerial_vantage.experiment.metrics``): ``LoS`` — steps the target had a clear line of
sight to the tracker (symmetric, so it equals the visible steps up to the FoV), and
``Exposed`` — the episode metric ``exposed_steps``, steps the tracker lay deeper than L inside
the target's true visibility region, unable to leave its sight within Δt (the "slack" of the
chapter-4 introduction); and the mean tracker-target distance (the zigzag's "falls
behind", fig. 4.7f).

The maze and city-block rows run on the chapter-3 worlds ``maze`` and ``city_blocks_2d``
(the thesis' own maze and city for chapter 4 are not given; these have the same kind of
corridors, halls and blocks).

Usage::

    python scripts/reproduce_table4_1.py [--risk vantage|sde|both] [--steps N] [--seed S]
                                         [--csv FILE]
"""

from __future__ import annotations

import argparse
import csv
import sys
from dataclasses import dataclass

import numpy as np

from aerial_vantage.experiment import run_episode
from aerial_vantage.world.world_file import load_world


@dataclass(frozen=True)
class Row:
    """One row of Table 4.1."""

    label: str
    world: str
    params: dict
    thesis: tuple[int, int, int]
    """(total steps, steps visible, times lost and regained) as printed in the thesis."""


ROWS = (
    Row("Corridor", "corridor", {}, (102, 102, 0)),
    Row("Corridor (L = V x 0.1 s)", "corridor", {"lookout_time": 0.1}, (102, 102, 0)),
    Row("Forest", "forest", {"lookout": 3.0}, (214, 214, 0)),
    Row("Zigzag (large L)", "zigzag", {"lookout": 3.0}, (130, 130, 0)),
    Row("Zigzag (small L)", "zigzag", {"lookout": 0.2}, (130, 130, 0)),
    Row("Maze", "maze", {"lookout": 1.0}, (730, 663, 8)),
    Row("City Blocks", "city_blocks_2d", {"lookout": 1.0}, (468, 466, 2)),
)
"""The lookout distances: large L = 3 m (the lookout regions of the two sides of the zigzag
merge), small L = 0.2 m (V times one control period). The thesis gives no L for the corridor;
its turn needs about 1 m, the default L = V Δt with Δt = 0.5 s (with Δt one control period
the band is too thin to carry the tracker across the pivot of the line of sight from one
corner of the block to the other, and the target is lost there)."""


def run_row(row: Row, risk: str, steps: int | None, seed: int) -> dict:
    """One episode and its Table 4.1 columns."""
    world = load_world(row.world)
    params = {**row.params, "risk": risk}
    result = run_episode(world, tracker="stealth2d", steps=steps, seed=seed, tracker_params=params)
    m = result.metrics
    tracker = result.array("tracker_pos")[:, :2]
    target = result.array("target_pos")[:, :2]
    visible = result.array("visible").astype(bool)
    lost_at = np.flatnonzero(visible[:-1] & ~visible[1:]) + 1
    regained = sum(1 for k in lost_at if visible[k:].any())  # seen again before the end
    return {
        "environment": row.label,
        "risk": risk,
        "lookout_m": m["exposure_slack"],
        "steps": m["steps"],
        "visible": m["visible_steps"],
        "lost": m["times_lost"],
        "regained": regained,
        "los": m["los_steps"],
        "exposed": m["exposed_steps"],
        "mean_distance_m": float(np.linalg.norm(tracker - target, axis=1).mean()),
        "collisions": m["collisions"],
        "thesis": row.thesis,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--risk", choices=("vantage", "sde", "both"), default="vantage")
    parser.add_argument(
        "--steps", type=int, default=None, help="control steps (default: each world's)"
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--csv", default=None, help="also write the rows to this CSV file")
    args = parser.parse_args(argv)
    risks = ("vantage", "sde") if args.risk == "both" else (args.risk,)
    rows = [run_row(row, risk, args.steps, args.seed) for risk in risks for row in ROWS]

    print(
        "| Environment | Risk | L (m) | Steps | Visible | Lost/regained | LoS | Exposed (> L) "
        "| Mean dist (m) | Collisions | Thesis (steps, visible, regained) |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(
            f"| {r['environment']} | {r['risk']} | {r['lookout_m']:.1f} | {r['steps']} "
            f"| {r['visible']} "
            f"| {r['lost']}/{r['regained']} | {r['los']} | {r['exposed']} "
            f"| {r['mean_distance_m']:.1f} | {r['collisions']} | {r['thesis']} |"
        )
    if args.csv:
        with open(args.csv, "w", newline="", encoding="utf-8") as f:
            writer = csv.DictWriter(f, fieldnames=list(rows[0]))
            writer.writeheader()
            writer.writerows(rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
