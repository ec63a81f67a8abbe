"""Record the reference trajectories of the bundled worlds (tests/data/trajectories.npz).

The trajectory regression test (tests/test_trajectory_regression.py) flies the same episodes
and compares them with these, to the bit: a change that should not change behaviour (a
refactor, a speed-up) must leave them as they are. Rerun this script only in a commit that
changes behaviour on purpose, and say so in its message.

The episodes are flown on a pinned floating-point platform (:data:`PINNED_PLATFORM`): the
script re-runs itself with it, so the test and a recording anywhere fly the same arithmetic.

    python scripts/record_trajectories.py [--out tests/data/trajectories.npz]
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
from pathlib import Path

import numpy as np

from aerial_vantage.experiment import run_episode
from aerial_vantage.world.world_file import bundled_worlds, load_world

STEPS = 40
"""Control steps per reference episode (enough to cross a few occlusion events, short enough
for the test suite)."""
TRACKERS_3D = ("vantage", "sde", "servo")
PINNED_PLATFORM = {
    "NPY_DISABLE_CPU_FEATURES": "X86_V4 AVX512_ICL AVX512_SPR",
    "OPENBLAS_CORETYPE": "Haswell",
}
"""Environment that pins the floating-point platform to x86-64-v3 (AVX2 and FMA). NumPy's SIMD
loops and OpenBLAS's kernels are chosen per CPU when they load (AVX-512 on one machine, AVX2
on another), and their last bits differ: unpinned, 37 of the 50 episodes differed between an
AVX-512 Xeon and an AVX2 EPYC, three of them by metres after a decision flipped. Measured on
the EPYC: OpenBLAS's Sandy Bridge kernels change 26 episodes, NumPy's x86-64-v2 loops 4."""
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


def platform_available() -> bool:
    """Whether this machine can run :data:`PINNED_PLATFORM` (an x86-64 CPU with AVX2 and FMA)."""
    from numpy._core._multiarray_umath import __cpu_features__

    machine = platform.machine().lower()
    return machine in ("x86_64", "amd64") and bool(__cpu_features__.get("X86_V3"))


def on_pinned_platform() -> bool:
    """Whether this process runs with :data:`PINNED_PLATFORM` (it must be set before NumPy
    loads)."""
    return all(os.environ.get(k) == v for k, v in PINNED_PLATFORM.items())


def main() -> None:
    if not on_pinned_platform():
        if not platform_available():
            sys.exit(
                "record_trajectories: the references are flown on x86-64-v3 (AVX2 and FMA); "
                "this machine has no such CPU"
            )
        os.execve(sys.executable, [sys.executable, *sys.argv], os.environ | PINNED_PLATFORM)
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
