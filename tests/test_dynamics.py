"""Helicopter dynamics: speed and acceleration bounds, point mode, collisions, determinism."""

from __future__ import annotations

import numpy as np
import pytest

from aerial_vantage.config import BuildingConfig, TargetConfig, TrackerConfig, WorldConfig
from aerial_vantage.sim import Simulation
from aerial_vantage.sim.dynamics import VelocityController, clip_norm


def open_world(motion: str = "waypoints") -> WorldConfig:
    return WorldConfig(
        name="open",
        tracker=TrackerConfig(start=(0.0, 0.0, 10.0), max_speed=3.0, max_accel=4.0),
        target=TargetConfig(
            start=(5.0, 0.0, 10.0),
            max_speed=2.0,
            motion=motion,
            waypoints=((25.0, 0.0, 10.0), (25.0, 20.0, 12.0)),
        ),
        buildings=(BuildingConfig(center=(0.0, 30.0), size=(10.0, 10.0, 20.0)),),
    )


def test_clip_norm_bounds_length_and_keeps_direction():
    v = clip_norm(np.array([3.0, 4.0, 0.0]), 1.0)
    np.testing.assert_allclose(v, [0.6, 0.8, 0.0])
    np.testing.assert_array_equal(clip_norm(np.array([0.1, 0.0, 0.0]), 1.0), [0.1, 0.0, 0.0])


def test_controller_acceleration_is_bounded():
    c = VelocityController(max_speed=3.0, max_accel=4.0)
    a = c.acceleration(np.zeros(3), np.array([100.0, 0.0, 0.0]))
    assert np.linalg.norm(a) == pytest.approx(4.0)


def test_controller_wrench_is_the_force_law_and_the_attitude_torque():
    # wrench_into (the simulation's path) against the law written out in NumPy, and
    # bit for bit against acceleration() and torque().
    c = VelocityController(max_speed=3.0, max_accel=4.0)
    rng = np.random.default_rng(0)
    mass = 2.5
    for _ in range(50):
        qvel = rng.normal(size=6) * rng.choice([0.1, 1.0, 5.0])
        v_cmd = rng.normal(size=3) * rng.choice([0.1, 1.0, 10.0])
        err = rng.normal(size=3) * 0.2
        rot, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        out = np.full(6, np.nan)
        c.wrench_into(out, mass, qvel, v_cmd, err, rot)
        cmd = v_cmd * min(1.0, 3.0 / np.linalg.norm(v_cmd))
        a = c.kp * (cmd - qvel[:3])
        a *= min(1.0, 4.0 / np.linalg.norm(a))
        np.testing.assert_allclose(out[:3], mass * a, rtol=1e-12, atol=1e-12)
        torque = rot @ (-c.k_att * err - c.k_rate * qvel[3:])
        np.testing.assert_allclose(out[3:], torque, rtol=1e-12, atol=1e-12)
        np.testing.assert_array_equal(out[:3], mass * c.acceleration(qvel[:3], v_cmd))
        np.testing.assert_array_equal(out[3:], c.torque(err, qvel[3:], rot))
        assert np.linalg.norm(out[:3]) <= mass * 4.0 * (1 + 1e-12)


def test_dynamic_mode_respects_speed_and_acceleration_bounds():
    sim = Simulation(open_world(), seed=0)
    cmd = np.array([10.0, 5.0, 2.0])  # beyond the speed bound on purpose
    v_prev = sim.body_velocity("tracker")
    speeds, accels = [], []
    for k in range(40):
        if k == 20:
            cmd = -cmd  # reverse hard
        sim.step(cmd)
        v = sim.body_velocity("tracker")
        speeds.append(np.linalg.norm(v))
        accels.append(np.linalg.norm(v - v_prev) / sim.dt)
        v_prev = v
    assert max(speeds) <= 3.0 * 1.01
    assert max(accels) <= 4.0 * 1.02
    assert speeds[19] == pytest.approx(3.0, rel=0.02)  # reaches the bound
    assert sim.collisions == 0
    assert sim.warnings() == []


def test_dynamic_mode_holds_altitude_at_rest():
    sim = Simulation(open_world(), seed=0)
    for _ in range(30):
        sim.step(np.zeros(3))
    assert sim.body_position("tracker")[2] == pytest.approx(10.0, abs=1e-3)


def test_point_mode_moves_exactly_v_dt():
    sim = Simulation(open_world(), seed=0, dynamics="point")
    p0 = sim.body_position("tracker")
    sim.step(np.array([1.0, -2.0, 0.5]))
    np.testing.assert_allclose(
        sim.body_position("tracker"), p0 + np.array([1.0, -2.0, 0.5]) * sim.dt, atol=1e-12
    )


def test_waypoint_target_flies_at_its_max_speed():
    sim = Simulation(open_world(), seed=0, dynamics="point")
    p0 = sim.body_position("target")
    for _ in range(10):
        sim.step(np.zeros(3))
    assert np.linalg.norm(sim.body_position("target") - p0) == pytest.approx(
        2.0 * 10 * sim.dt, rel=1e-6
    )


def test_collision_with_a_building_is_physical_and_counted():
    sim = Simulation(open_world(), seed=0)
    for _ in range(150):
        sim.step(np.array([0.0, 3.0, 0.0]))  # straight into the building at y = 25
    assert sim.collisions >= 1
    assert sim.body_position("tracker")[1] < 25.0  # did not pass through


def test_target_flies_through_a_hovering_tracker_unstalled():
    # The fair rule: the helicopters never push each other. The target's line runs straight
    # through the hovering tracker's centre; with contacts between them it would be stopped
    # (or deflected) by the tracker's hull.
    world = WorldConfig(
        name="head_on",
        tracker=TrackerConfig(start=(0.0, 0.0, 5.0), max_speed=3.0),
        target=TargetConfig(start=(-6.0, 0.0, 5.0), max_speed=2.0, waypoints=((6.0, 0.0, 5.0),)),
    )
    sim = Simulation(world, seed=0)
    gaps, xs = [], []
    for _ in range(80):
        sim.step(np.zeros(3))
        gaps.append(np.linalg.norm(sim.body_position("target") - sim.body_position("tracker")))
        xs.append(sim.body_position("target")[0])
    assert min(gaps) < 0.2  # the hulls (0.5 m spheres) overlapped: it went through
    assert xs[-1] > 5.5  # ... and on to the far waypoint
    xs = np.array(xs)
    near = np.abs(xs[:-1]) < 2.0  # the steps around the tracker
    assert near.sum() >= 15
    assert np.all(np.diff(xs)[near] > 0.19)  # at full speed there (2 m/s x 0.1 s)
    assert sim.collisions == 0
    np.testing.assert_allclose(sim.body_position("tracker"), [0.0, 0.0, 5.0], atol=0.05)


@pytest.mark.parametrize("motion", ["waypoints", "random", "evasive"])
@pytest.mark.parametrize("dynamics", ["dynamic", "point"])
def test_same_seed_same_trajectory(motion, dynamics):
    def run(seed):
        sim = Simulation(open_world(motion), seed=seed, dynamics=dynamics)
        out = []
        for k in range(25):
            sim.step(np.array([np.sin(0.3 * k), 1.0, 0.2]))
            out.append(np.concatenate([sim.body_position("tracker"), sim.body_position("target")]))
        return np.array(out)

    np.testing.assert_array_equal(run(7), run(7))
    if motion == "random":
        assert not np.array_equal(run(7), run(8))
