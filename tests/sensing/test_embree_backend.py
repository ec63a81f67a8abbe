"""The Embree (BVH) laser backend gives the MuJoCo-only backend's scans within 1 mm."""

from __future__ import annotations

import numpy as np
import pytest

from aerial_vantage.sim import Simulation
from aerial_vantage.world.world_file import bundled_worlds, load_world

# A small offset off the worlds' round-number coordinates: a ray that passes exactly through
# a box edge is a measure-zero tie the two backends may break differently.
OFFSET = np.array([0.0123, 0.0271, 0.0037])


@pytest.mark.parametrize("name", sorted(bundled_worlds()))
def test_embree_matches_mujoco_on_bundled_worlds(name):
    world = load_world(name)
    sims = [Simulation(world, seed=0, backend=b) for b in ("mujoco", "embree")]
    for sim in sims:
        sim.place(tracker=np.asarray(world.tracker.start) + OFFSET)
    a, b = (s.sweep() for s in sims)
    np.testing.assert_array_equal(np.isfinite(a.ranges), np.isfinite(b.ranges))
    both = np.isfinite(a.ranges)
    np.testing.assert_allclose(a.ranges[both], b.ranges[both], atol=1e-3, rtol=0)
    np.testing.assert_array_equal(a.geom_ids, b.geom_ids)
    np.testing.assert_array_equal(a.target_mask, b.target_mask)


def test_embree_matches_mujoco_while_flying():
    world = load_world("urban_blocks")
    sims = [Simulation(world, seed=0, backend=b, dynamics="point") for b in ("mujoco", "embree")]
    for sim in sims:
        sim.place(tracker=np.asarray(world.tracker.start) + OFFSET)
    for k in range(5):
        a, b = (s.step(np.array([1.0, 0.3 * k, 0.1])) for s in sims)
        both = np.isfinite(a.ranges) & np.isfinite(b.ranges)
        assert (np.isfinite(a.ranges) != np.isfinite(b.ranges)).sum() <= 2
        np.testing.assert_allclose(a.ranges[both], b.ranges[both], atol=1e-3, rtol=0)


def test_embree_matches_mujoco_with_noise_and_dropout():
    """Both backends report the same hits, so the seeded noise and dropouts fall alike."""
    import dataclasses

    world = load_world("urban_blocks")
    world = dataclasses.replace(
        world, sensor=dataclasses.replace(world.sensor, noise_sigma=0.02, dropout=0.05)
    )
    a, b = (Simulation(world, seed=3, backend=name).sweep() for name in ("mujoco", "embree"))
    np.testing.assert_array_equal(np.isnan(a.ranges), np.isnan(b.ranges))
    both = np.isfinite(a.ranges) & np.isfinite(b.ranges)
    assert (np.isfinite(a.ranges) != np.isfinite(b.ranges)).sum() <= 2
    np.testing.assert_allclose(a.ranges[both], b.ranges[both], atol=1e-3, rtol=0)
