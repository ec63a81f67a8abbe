"""The bundled worlds fly as they did when their reference trajectories were recorded
(``scripts/record_trajectories.py``), to the bit: refactors and speed-ups change no behaviour.

A commit that changes behaviour on purpose re-records them and says so."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).parent.parent
REFERENCE = ROOT / "tests" / "data" / "trajectories.npz"

_spec = importlib.util.spec_from_file_location(
    "record_trajectories", ROOT / "scripts" / "record_trajectories.py"
)
record = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(record)


@pytest.fixture(scope="module")
def reference():
    with np.load(REFERENCE) as data:
        return {k: data[k] for k in data.files}


def test_reference_covers_every_bundled_world(reference):
    assert set(reference) == {f"{w}__{t}" for w, t in record.reference_episodes()}


@pytest.mark.parametrize(("world", "tracker"), record.reference_episodes())
def test_trajectory_unchanged(world, tracker, reference):
    flown = record.fly(world, tracker)
    expected = reference[f"{world}__{tracker}"]
    np.testing.assert_array_equal(flown, expected)
