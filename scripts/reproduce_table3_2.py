"""Reproduce thesis Table 3.2: servo vs SDE vs vantage in an office (section 3.7.2).

A differential-drive tracker with the SICK-like laser of the ``office`` world (180° field of
view, 0.5°, 8 m) follows a target along three paths through rooms, doors and the corridor.
Prints the table in the thesis' form and writes a top view of each run.

Usage::

    python scripts/reproduce_table3_2.py [--steps N] [--seed S] [--out DIR]
"""

from __future__ import annotations

import argparse
import tomllib
from pathlib import Path

from _plotting import output_dir
from _tables import as_the_thesis_ran, print_table, top_view

from aerial_vantage.experiment import run_episode
from aerial_vantage.world.world_file import parse_world, resolve_world

TRACKERS = ["servo2d", "sde2d", "vantage2d"]
# (tracker start, target start, waypoints); path 1 is the world file's own.
PATHS = {
    2: (
        (12.0, 2.0),
        (15.0, 4.0),
        [
            (16.0, 7.0),
            (16.0, 10.0),
            (7.5, 10.0),
            (7.5, 14.0),
            (3.0, 16.0),
            (9.0, 18.0),
            (7.5, 13.0),
            (7.5, 10.0),
            (2.0, 10.0),
        ],
    ),
    3: (
        (24.0, 18.0),
        (27.0, 15.0),
        [
            (27.5, 12.5),
            (27.5, 10.0),
            (16.0, 10.0),
            (16.0, 6.0),
            (12.0, 3.0),
            (19.0, 2.0),
            (16.0, 6.5),
            (16.0, 10.0),
            (5.5, 10.0),
            (5.5, 5.0),
        ],
    ),
}


def office_path(k: int):
    raw = tomllib.loads(resolve_world("office").read_text())
    if k in PATHS:
        z = raw["planar"]["altitude"]
        tracker, target, waypoints = PATHS[k]
        raw["tracker"] = {**raw["tracker"], "start": [*tracker, z]}
        raw["target"] = {
            **raw["target"],
            "start": [*target, z],
            "waypoints": [[*w, z] for w in waypoints],
        }
    return as_the_thesis_ran(parse_world(raw, f"office path {k}"))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=None)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--out", default=".", type=output_dir, help="directory of the figures (created)"
    )
    args = parser.parse_args()
    rows = []
    for k in (1, 2, 3):
        world = office_path(k)
        results = {
            t: run_episode(world, t, steps=args.steps, seed=args.seed, mobility="diffdrive")
            for t in TRACKERS
        }
        steps = next(iter(results.values())).metrics["steps"]
        rows.append((f"{k}.", steps, results))
        top_view(world, results, Path(args.out) / f"table3_2_path{k}.png", f"office path {k}")
    print_table("Table 3.2 (differential drive, 180° FoV, 8 m)", rows, TRACKERS)
    print(
        "thesis (visible %): 1. servo 22, SDE 19, vantage 85; 2. servo 39, SDE 17, vantage 42; "
        "3. servo 26, SDE 20, vantage 33"
    )


if __name__ == "__main__":
    main()
