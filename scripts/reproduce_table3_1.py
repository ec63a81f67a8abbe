"""Reproduce thesis Table 3.1: vantage vs SDE in the maze and the city blocks (section 3.7.1).

Holonomic point trackers (exact v*dt motion) with an omnidirectional laser on the planar
slice; visual servo is run beside them. Prints the table in the thesis' form (target steps,
visible steps (%), times lost with loss lengths) and writes a top view of each run.

Usage::

    python scripts/reproduce_table3_1.py [--steps N] [--seed S] [--out DIR]
"""

from __future__ import annotations

import argparse
from pathlib import Path

from _plotting import output_dir
from _tables import as_the_thesis_ran, print_table, top_view

from aerial_vantage.experiment import run_episode
from aerial_vantage.world.world_file import load_world

TRACKERS = ["vantage2d", "sde2d", "servo2d"]
WORLDS = [("Maze", "maze"), ("City Blocks", "city_blocks_2d")]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=None)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--out", default=".", type=output_dir, help="directory of the figures (created)"
    )
    args = parser.parse_args()
    rows = []
    for label, name in WORLDS:
        world = as_the_thesis_ran(load_world(name))
        results = {
            t: run_episode(world, t, steps=args.steps, seed=args.seed, dynamics="point")
            for t in TRACKERS
        }
        steps = next(iter(results.values())).metrics["steps"]
        rows.append((label, steps, results))
        top_view(world, results, Path(args.out) / f"table3_1_{name}.png", label)
    print_table("Table 3.1 (holonomic, omnidirectional)", rows, TRACKERS)
    print(
        "thesis: Maze 82 steps, SDE 35 (43%) lost 2 (11, 12), vantage 74 (90%) lost 1 (8); "
        "City Blocks 156 steps, SDE 78 (49%) lost 6, vantage 131 (84%) lost 2 (13, 12)"
    )


if __name__ == "__main__":
    main()
