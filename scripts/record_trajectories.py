"""Record the reference trajectories of the bundled worlds (tests/data/trajectories.npz).

The trajectory regression test (tests/test_trajectory_regression.py) flies the same episodes
and compares them with these, to the bit: a change that should not change behaviour (a
refactor, a speed-up) must leave them as they are. Rerun this script only in a commit that
changes behaviour on purpose, and say so in its message.

    python scripts/record_trajectories.py [--out tests/data/trajectories.npz]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from aerial_vantage.config import bundled_worlds, load_world
from aerial_vantage.experiment import run_episode

STEPS = 40
"""Control steps per reference episode (enough to cross a few occlusion events, short enough
for the test suite)."""
TRACKERS_3D = ("vantage", "sde", "servo")
TRACKERS_PLANAR = ("vantage2d", "stealth2d", "sde2d", "servo2d")


def reference_episodes() -> list[tuple[str, str]]:
    """(world, tracker) of every reference episode: each bundled world with the trackers it is
    made for (the planar ones in a world with a [planar] slice)."""
    out = []
    for name in bundled_worlds():
        planar = load_world(name).planar is not None
        out += [(name, t) for t in (TRACKERS_PLANAR if planar else TRACKERS_3D)]
    return out


def fly(world: str, tracker: str) -> np.ndarray:
    """(STEPS, 9) float64: tracker position, target position and command at every step."""
    result = run_episode(world, tracker, steps=STEPS, seed=0)
    return np.concatenate(
        [result.array("tracker_pos"), result.array("target_pos"), result.array("command")],
        axis=1,
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--out", default=str(Path(__file__).parent.parent / "tests" / "data" / "trajectories.npz")
    )
    args = parser.parse_args()
    arrays = {f"{w}__{t}": fly(w, t) for w, t in reference_episodes()}
    np.savez_compressed(args.out, **arrays)
    print(f"{args.out}: {len(arrays)} episodes of {STEPS} steps")


if __name__ == "__main__":
    main()
