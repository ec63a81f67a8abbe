"""The bundled worlds fly as they did when their reference trajectories were recorded
(``scripts/record_trajectories.py``), to the bit: refactors and speed-ups change no behaviour.

A commit that changes behaviour on purpose re-records them and says so. The flights run in a
subprocess on the script's pinned floating-point platform (x86-64-v3 NumPy loops and
OpenBLAS kernels), the one the references were recorded on, so that the comparison holds on
any x86-64 machine with AVX2 and FMA, whichever kernels it would pick by itself."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).parent.parent
REFERENCE = ROOT / "tests" / "data" / "trajectories.npz"
SCRIPT = ROOT / "scripts" / "record_trajectories.py"

_spec = importlib.util.spec_from_file_location("record_trajectories", SCRIPT)
record = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(record)


@pytest.fixture(scope="module")
def reference():
    with np.load(REFERENCE) as data:
        return {k: data[k] for k in data.files}


@pytest.fixture(scope="module")
def flown(tmp_path_factory):
    """Every reference episode flown now, by the recording script on the pinned platform."""
    if not record.platform_available():
        pytest.skip(
            "this CPU lacks x86-64-v3 (AVX2 and FMA), the pinned floating-point platform the "
            "reference trajectories are flown on bit for bit; no other comparison would be exact"
        )
    out = tmp_path_factory.mktemp("trajectories") / "flown.npz"
    subprocess.run([sys.executable, str(SCRIPT), "--out", str(out)], check=True, cwd=ROOT)
    with np.load(out) as data:
        return {k: data[k] for k in data.files}


def test_reference_covers_every_bundled_world(reference):
    assert set(reference) == {f"{w}__{t}" for w, t in record.reference_episodes()}


@pytest.mark.parametrize(("world", "tracker"), record.reference_episodes())
def test_trajectory_unchanged(world, tracker, reference, flown):
    np.testing.assert_array_equal(flown[f"{world}__{tracker}"], reference[f"{world}__{tracker}"])
