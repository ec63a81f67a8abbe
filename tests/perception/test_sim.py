"""Perception on MuJoCo-made scans of the bundled worlds (the laser of aerial_vantage.sensing)."""

from __future__ import annotations

import dataclasses

import numpy as np

from aerial_vantage.perception import Perception, TrackerState
from aerial_vantage.perception.scene import PLANE_HORIZONTAL, PLANE_VERTICAL
from aerial_vantage.sim import Simulation
from aerial_vantage.world.world_file import load_world


def perceive(scan):
    return Perception()(scan, TrackerState(np.asarray(scan.origin), np.zeros(3)))


def test_single_wall_top_edge_from_in_front():
    """single_wall: a 40 m x 8 m wall, 0.5 m thick, its front face at y = 11.75. From in
    front and below its top, the top edge is one horizontal plane, within 0.2 m of the
    front top edge and 3 deg of the plane through the sensor and that edge; the two wall
    ends are vertical planes."""
    sim = Simulation(load_world("single_wall"), seed=0)
    sim.place(tracker=(0.0, 0.0, 4.0), target=(-6.0, -6.0, 5.0))
    scan = sim.sweep()
    assert scan.target_mask.any()
    planes = perceive(scan).planes
    horizontal = np.flatnonzero(planes.kind == PLANE_HORIZONTAL)
    assert horizontal.size == 1
    i = int(horizontal[0])
    a, b = planes.edge_start[i], planes.edge_end[i]
    for p in (a, b):
        assert abs(p[1] - 11.75) < 0.2 and abs(p[2] - 8.0) < 0.2
    assert abs(a[0] - b[0]) > 35.0
    o = np.asarray(scan.origin)
    n_true = np.cross(np.array([-20.0, 11.75, 8.0]) - o, np.array([20.0, 11.75, 8.0]) - o)
    n_true /= np.linalg.norm(n_true)
    assert np.degrees(np.arccos(abs(planes.n_hat[i] @ n_true))) < 3.0
    # Visible side: above the wall.
    assert (np.array([0.0, 11.75, 10.0]) - o) @ planes.n_hat[i] > 0
    assert np.sum(planes.kind == PLANE_VERTICAL) == 2


def test_urban_blocks_plane_count_is_robust_to_noise_and_dropout():
    """2 cm range noise and 5 % dropout change the plane count by at most 20 %."""
    world = load_world("urban_blocks")
    noisy_laser = dataclasses.replace(world.sensor, noise_sigma=0.02, dropout=0.05)
    for tracker in ((11.5, -3.0, 7.0), (28.0, 13.0, 8.0), (43.0, 27.5, 10.0)):
        target = (tracker[0] + 2.0, tracker[1] + 3.0, tracker[2])
        sim = Simulation(world, seed=0)
        sim.place(tracker=tracker, target=target)
        clean = len(perceive(sim.sweep()).planes)
        assert clean > 10
        for seed in (1, 2):
            sim = Simulation(world, seed=seed, laser=noisy_laser)
            sim.place(tracker=tracker, target=target)
            noisy = len(perceive(sim.sweep()).planes)
            assert abs(noisy - clean) <= 0.2 * clean, (tracker, seed, noisy, clean)
