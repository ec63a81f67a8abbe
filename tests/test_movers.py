"""Moving obstacles ([[movers]]): parsing and bad input, the model, their motion, what the
laser and the ground truth make of them, and the tracker's collisions with them."""

from __future__ import annotations

import copy
import os
import subprocess
import sys
import tomllib

import mujoco
import numpy as np
import pytest

from aerial_vantage.errors import WorldFileError
from aerial_vantage.sim import Simulation
from aerial_vantage.world.movers import max_mover_speed, place_movers
from aerial_vantage.world.world_file import parse_world
from aerial_vantage.world.world_writer import world_to_toml

BASE = {
    "name": "movers",
    "dt": 0.1,
    "steps": 50,
    "buildings": [{"center": [0.0, 0.0], "size": [10.0, 10.0, 12.0]}],
    "tracker": {"start": [-12.0, -9.0, 6.0], "max_speed": 3.0},
    "target": {"start": [-2.0, -9.0, 6.0], "max_speed": 2.0, "waypoints": [[6.0, -9.0, 6.0]]},
}
CROSSING = {
    "shape": "box",
    "size": [1.0, 1.0, 2.0],
    "speed": 1.0,
    "motion": "crossing",
    "start": [-7.0, -13.0, 6.0],
    "waypoints": [[-7.0, -7.0, 6.0]],
}
CROWD = {
    "shape": "sphere",
    "size": 0.8,
    "speed": 1.5,
    "motion": "random",
    "count": 5,
    "region": [[-20.0, -20.0, 4.0], [20.0, -6.0, 8.0]],
    "seed": 2,
}


def world(*movers, **top):
    data = copy.deepcopy(BASE)
    data.update(top)
    data["movers"] = [copy.deepcopy(m) for m in movers]
    return parse_world(data, "w.toml")


def test_round_trip_through_toml():
    w = world(CROSSING, CROWD, {**CROSSING, "motion": "waypoints", "size": 2.0})
    assert parse_world(tomllib.loads(world_to_toml(w)), w.source) == w
    assert [m.shape for m in w.movers] == ["box", "sphere", "box"]
    assert w.movers[1].size == (0.8, 0.8, 0.8) and w.movers[2].size == (2.0, 2.0, 2.0)


@pytest.mark.parametrize(
    ("change", "key", "words"),
    [
        ({"shape": "cone"}, "movers[0].shape", "'box', 'sphere'"),
        ({"motion": "teleport"}, "movers[0].motion", "'waypoints', 'random', 'crossing'"),
        ({"start": [0.0, 0.0, 6.0]}, "movers[0].start", "buildings[0]"),
        ({"waypoints": [[7.0, 7.0, 6.0]]}, "movers[0].waypoints[0]", "meets buildings[0]"),
        ({"speed": 1000.0}, "movers[0].speed", "at most 50 (m/s)"),
        ({"start": [-7.0, -13.0, 0.2]}, "movers[0].start", "above the ground"),
        ({"colour": "red"}, "movers[0].colour", "unknown key"),
        ({"count": 3}, "movers[0].count", 'only with motion = "random"'),
        ({"size": [1.0, -1.0, 1.0]}, "movers[0].size", "positive"),
    ],
)
def test_bad_mover_names_file_and_key(change, key, words):
    with pytest.raises(WorldFileError) as err:
        world({**CROSSING, **change})
    message = str(err.value)
    assert message.startswith(f"w.toml: {key}: ") and words in message
    assert "\n" not in message


def test_crowd_that_cannot_fit_is_refused():
    tiny = {**CROWD, "count": 50, "region": [[-20.0, -20.0, 4.0], [-16.0, -16.0, 4.0]]}
    with pytest.raises(WorldFileError, match=r"movers\[0\]\.count: cannot place 50 movers"):
        world(tiny)


def test_speed_bound_is_half_the_smallest_half_extent_per_physics_step():
    w = world({**CROSSING, "size": [1.0, 0.4, 2.0]})
    # 0.5 * 0.2 m per 5 ms step
    assert max_mover_speed(w.movers[0]) == pytest.approx(20.0)


def test_bad_mover_on_the_command_line_exits_2(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text(
        world_to_toml(world(CROSSING)).replace('shape = "box"', 'shape = "pyramid"'),
        encoding="utf-8",
    )
    proc = subprocess.run(
        [sys.executable, "-m", "aerial_vantage", "run", str(path), "--steps", "2"],
        capture_output=True,
        text=True,
        env={**os.environ},
        timeout=120,
    )
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "bad.toml" in lines[0] and "movers[0].shape" in lines[0]


def test_random_placement_is_seeded_and_clear():
    a, b = place_movers(world(CROWD)), place_movers(world(CROWD))
    assert len(a) == 5 and [m.name for m in a] == [f"mover{k}" for k in range(5)]
    np.testing.assert_array_equal([m.path[0] for m in a], [m.path[0] for m in b])
    other = place_movers(world({**CROWD, "seed": 3}))
    assert not np.array_equal([m.path[0] for m in a], [m.path[0] for m in other])
    starts = np.array([m.path[0] for m in a])
    assert np.all(np.abs(starts[:, 1]) > 5.0 + 0.4)  # the building spans |y| <= 5


def test_movers_are_mocap_bodies_the_laser_group_holds_and_the_target_ignores():
    sim = Simulation(world(CROSSING, CROWD))
    m = sim.model
    bodies = sim.built.mover_body_ids()
    assert len(bodies) == 6 and np.all(m.body_mocapid[bodies] >= 0)
    geoms = np.flatnonzero(np.isin(m.geom_bodyid, bodies))
    assert np.all(m.geom_group[geoms] == 2) and np.all(m.geom_contype[geoms] == 1)
    target = m.body("target/helicopter").id
    sig = m.exclude_signature
    excluded = set(zip((sig >> 16).tolist(), (sig & 0xFFFF).tolist(), strict=True))
    assert all((min(b, target), max(b, target)) in excluded for b in bodies.tolist())


def test_crossing_goes_to_and_fro_at_its_speed():
    sim = Simulation(world(CROSSING), dynamics="point")
    ys = []
    for _ in range(150):  # 15 s: 6 m out, 6 m back, 3 m out again
        sim.step(np.zeros(3))
        ys.append(sim.mover_positions()[0, 1])
    ys = np.array(ys)
    assert ys.max() == pytest.approx(-7.0) and ys.min() == pytest.approx(-13.0)
    np.testing.assert_allclose(np.abs(np.diff(ys)), 0.1, atol=1e-9)  # 1 m/s x 0.1 s
    assert ys[-1] == pytest.approx(-10.0)


def test_random_movers_stay_clear_of_the_city_and_repeat_with_the_seed():
    def fly(seed):
        sim = Simulation(world(CROWD), seed=seed, dynamics="point")
        out = []
        for _ in range(60):
            sim.step(np.zeros(3))
            out.append(sim.mover_positions())
        return np.array(out)

    a, b, c = fly(0), fly(0), fly(1)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    inside = (np.abs(a[..., 0]) < 5.0 + 0.4) & (np.abs(a[..., 1]) < 5.0 + 0.4)
    assert not inside.any()  # the building spans |x|, |y| <= 5 up to 12 m, the crowd 4-8 m
    step = np.linalg.norm(np.diff(a, axis=0), axis=2)
    assert step.max() <= 1.5 * 0.1 + 1e-9


@pytest.mark.parametrize("backend", ["prism", "mujoco"])
def test_the_laser_sees_movers_and_never_labels_them_target(backend):
    sim = Simulation(world(CROSSING), backend=backend)
    scan = sim.sweep()
    mover_geom = sim.model.geom("mover0").id
    hits = scan.geom_ids == mover_geom
    assert hits.sum() > 50 and not np.any(scan.target_mask & hits)
    # The nearest face of the box (x = -7.5) from the tracker at x = -12, straight ahead.
    assert np.all(scan.hit_points()[hits][:, 0] >= -7.5 - 1e-6)


def test_prism_and_mujoco_backends_agree_with_movers_moving():
    scans = {}
    for backend in ("prism", "mujoco"):
        sim = Simulation(world(CROSSING, CROWD), backend=backend, seed=4)
        for _ in range(5):
            scan = sim.step(np.array([1.0, 0.0, 0.0]))
        scans[backend] = scan
    np.testing.assert_array_equal(scans["prism"].geom_ids, scans["mujoco"].geom_ids)
    np.testing.assert_allclose(scans["prism"].ranges, scans["mujoco"].ranges, atol=1e-9)


def test_a_mover_between_tracker_and_target_blocks_the_true_line_of_sight():
    # The crossing box's path runs across the line from the tracker to the target (y = -9).
    sim = Simulation(world({**CROSSING, "start": [-7.0, -9.0, 6.0]}), dynamics="point")
    assert sim.target_loss_reason() == "blocked" and not sim.tracker_los()
    free = Simulation(world(), dynamics="point")
    assert free.target_loss_reason() == ""


def test_driving_into_a_mover_is_a_collision_and_the_target_flies_through():
    ahead = {**CROSSING, "start": [-9.0, -9.0, 6.0], "waypoints": [[-9.0, -12.0, 6.0]]}
    ahead["speed"] = 0.1
    sim = Simulation(world(ahead))
    for _ in range(20):
        sim.step(np.array([3.0, 0.0, 0.0]))
    assert sim.collisions == 1 and sim.mover_collisions == 1
    assert sim.body_position("tracker")[0] < -9.5 - 0.5 + 0.05  # pushed back, not through
    # Target sweeps right through the mover: no contact with it.
    through = {**ahead, "start": [1.0, -9.0, 6.0], "waypoints": [[1.0, -12.0, 6.0]]}
    sim = Simulation(world(through))
    target_geoms = set(sim.built.geom_ids("target").tolist())
    mover = sim.model.geom("mover0").id
    overlap = False
    for _ in range(60):
        sim.step(np.zeros(3))
        gap = np.abs(sim.body_position("target") - sim.mover_positions()[0]) - [0.5, 0.5, 1.0]
        overlap |= bool(np.all(gap < 0.5))  # the hull sphere (0.5 m) inside the box's reach
        n = sim.data.ncon
        pairs = zip(
            sim.data.contact.geom1[:n].tolist(), sim.data.contact.geom2[:n].tolist(), strict=True
        )
        assert not any({a, b} & target_geoms and mover in (a, b) for a, b in pairs)
    assert overlap and sim.body_position("target")[0] > 2.0
    assert not sim.warnings()


def test_worlds_without_movers_build_the_same_model():
    sim = Simulation(world())
    assert sim.movers is None and sim.built.mover_body_ids().size == 0
    assert sim.model.nmocap == 0
    assert mujoco.mj_name2id(sim.model, mujoco.mjtObj.mjOBJ_BODY, "mover0") == -1


class _Straight:
    """Flies +x at 3 m/s whatever it sees."""

    name, planar = "straight", False

    def reset(self) -> None:
        pass

    def act(self, scene, dt):
        from aerial_vantage.tracking.base import TrackerOutput

        return TrackerOutput(np.array([3.0, 0.0, 0.0]))


def test_the_episode_counts_the_collisions_with_movers_apart():
    from aerial_vantage.experiment.episode import run_episode

    ahead = {**CROSSING, "start": [-9.0, -9.0, 6.0], "waypoints": [[-9.0, -12.0, 6.0]]}
    ahead["speed"] = 0.1
    result = run_episode(world(ahead), _Straight(), steps=20)
    assert result.metrics["collisions"] == 1 and result.metrics["mover_collisions"] == 1
    assert sum(r.mover_collision for r in result.records) == 1
    clear = run_episode(world(), _Straight(), steps=20)
    assert clear.metrics["mover_collisions"] == 0


class _Hover:
    """Asks to hover wherever it is, through the emergency actions every 3-D tracker shares
    (:func:`~aerial_vantage.tracking.constraints.constrain_for`)."""

    name, planar = "hover", False

    def __init__(self, **params) -> None:
        from types import SimpleNamespace

        from aerial_vantage.tracking.constraints import EmergencyParams

        self.params = EmergencyParams(**params)
        self.context = SimpleNamespace(max_speed=3.0, max_accel=8.0, radius=0.6)
        self.movers: list = []

    def reset(self) -> None:
        self.movers.clear()

    def act(self, scene, dt):
        from aerial_vantage.tracking.base import TrackerOutput
        from aerial_vantage.tracking.constraints import constrain_for

        self.movers.append(scene.movers)
        out = constrain_for(np.zeros(3), scene, self.context, self.params, dt)
        return TrackerOutput(out.velocity)


def test_a_tracker_in_a_mover_s_path_keeps_clear_of_it_in_its_moving_frame():
    """A target-sized box crosses at 1.5 m/s right through where the tracker hovers. The
    range-only detector tracks it (``LocalScene.movers``: its velocity, its returns), and the
    emergency action keeps eq. 3.24's clearance in its moving frame: the tracker moves off and
    is not hit. With ``mover_clearance = 0`` (its returns kept off as they stand, the
    thesis' rule) hovering stays feasible, and the box runs into the tracker."""
    from aerial_vantage.experiment.episode import run_episode

    path = {**CROSSING, "size": [1.0, 1.0, 1.0], "speed": 1.5}
    path |= {"start": [-12.0, -1.0, 6.0], "waypoints": [[-12.0, -17.0, 6.0]]}
    w = world(path)
    assert w.sensor.detector == "cluster"
    moved = _Hover()
    result = run_episode(w, moved, steps=80)
    assert result.metrics["mover_collisions"] == 0 and result.metrics["collisions"] == 0
    # the detector handed the box on with its velocity before it came near
    seen = [m for m in moved.movers if len(m)]
    assert len(seen) >= 20
    v = np.array([m.velocity[0] for m in seen[5:]])
    np.testing.assert_allclose(np.median(v, axis=0), [0.0, -1.5, 0.0], atol=0.3)
    assert all(len(m.points) and np.isfinite(m.points).all() for m in seen)
    start = np.array(BASE["tracker"]["start"])
    assert max(np.linalg.norm(np.array(r.tracker_pos) - start) for r in result.records) > 1.0
    still = run_episode(w, _Hover(mover_clearance=0.0), steps=80)
    assert still.metrics["mover_collisions"] >= 1
