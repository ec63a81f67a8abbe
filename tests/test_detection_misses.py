"""Why the range-only detector missed the target (``StepRecord.detection_miss`` and the
``missed_*_steps`` metrics): each reason is produced by the mechanism it names."""

from __future__ import annotations

import dataclasses
from typing import Any

import pytest

from aerial_vantage.experiment import run_episode
from aerial_vantage.records import DETECTION_MISSES
from aerial_vantage.world.world_file import load_world


class _Misses:
    def start(self, world, info: dict[str, Any]) -> None:
        self.records: list[Any] = []

    def step(self, record, scan, scene, output) -> None:
        self.records.append(record)

    def finish(self, result) -> None:
        pass


def _episode(detector: dict[str, Any], sensor: str = "cluster", steps: int = 8):
    base = load_world("single_wall")
    world = dataclasses.replace(
        base, detector=detector, sensor=dataclasses.replace(base.sensor, detector=sensor)
    )
    seen = _Misses()
    result = run_episode(world, "servo", steps=steps, seed=0, observers=[seen])
    return seen.records, result.metrics


@pytest.mark.parametrize(
    ("detector", "why"),
    [
        # every return within 100 m of the ground counts as attached to it: plenty of the
        # target's returns, no candidate
        ({"segmentation": {"ground_clearance": 100.0}}, "no_candidate"),
        # a candidate needs more returns than the target shows
        ({"segmentation": {"min_rays": 100_000}}, "few_returns"),
        # the target's candidate is there, but the gate around the prediction has no room
        ({"confirmation": {"gate_probability": 1e-12}}, "not_taken"),
    ],
)
def test_each_miss_is_put_down_to_the_mechanism_that_caused_it(detector, why):
    records, m = _episode(detector)
    seen = [r for r in records if r.oracle_detected]
    assert len(seen) == len(records)  # the target is in view throughout
    assert all(not r.detection_on_target and r.detection_miss == why for r in seen)
    assert m[f"missed_{why}_steps"] == len(seen)
    assert m["detection_recall"] == 0.0
    for other in set(DETECTION_MISSES) - {why}:
        assert m[f"missed_{other}_steps"] == 0


def test_no_miss_is_reported_where_the_target_was_found_or_with_the_oracle():
    records, m = _episode({})
    assert m["detection_recall"] > 0.5  # the first scans confirm the track
    missed = sum(r.oracle_detected and not r.detection_on_target for r in records)
    assert sum(m[f"missed_{why}_steps"] for why in DETECTION_MISSES) == missed
    assert all(r.detection_miss == "" for r in records if r.detection_on_target)
    records, m = _episode({"segmentation": {"max_extent": 0.2}}, sensor="oracle")
    assert all(r.detection_miss == "" for r in records)
    assert all(m[f"missed_{why}_steps"] == 0 for why in DETECTION_MISSES)
