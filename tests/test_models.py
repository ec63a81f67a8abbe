"""Every model and bundled world compiles and steps without MuJoCo warnings."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from aerial_vantage.sim import Simulation
from aerial_vantage.world.builder import build_spec, build_world, helicopter_path
from aerial_vantage.world.movers import place_movers
from aerial_vantage.world.world_file import bundled_worlds, load_world

WORLDS = sorted(bundled_worlds())


def test_helicopter_model_compiles_alone_and_has_named_parts():
    model = mujoco.MjModel.from_xml_path(str(helicopter_path()))
    assert model.nbody == 2 and model.njnt == 1 and model.nsite == 1
    assert model.site("laser").id == 0
    assert model.geom("hull").contype == 1
    # visual geoms do not collide
    visual = [i for i in range(model.ngeom) if model.geom_group[i] == 2]
    assert visual and all(
        model.geom_contype[i] == 0 and model.geom_conaffinity[i] == 0 for i in visual
    )


def test_bundled_world_list_has_the_issue_worlds():
    assert {"single_wall", "two_buildings", "urban_blocks", "city_grid", "room_with_exit"} <= set(
        WORLDS
    )


@pytest.mark.parametrize("name", WORLDS)
def test_world_compiles_and_steps_without_warnings(name):
    world = load_world(name)
    built = build_world(world)
    m = built.model
    n_static = len(world.buildings) + len(world.walls)
    heli = mujoco.MjModel.from_xml_path(str(helicopter_path()))
    n_movers = len(place_movers(world)) if world.movers else 0
    # pinned sizes: ground + static boxes + two helicopters + one mocap body and geom per mover
    assert m.nbody == 3 + n_movers and m.nmocap == n_movers
    assert m.ngeom == 1 + n_static + 2 * heli.ngeom + n_movers
    assert m.nq == 14 and m.nv == 12
    assert m.opt.timestep == pytest.approx(0.005)
    sim = Simulation(world, seed=0)
    for _ in range(5):
        sim.step(np.zeros(3))
    assert sim.warnings() == []
    assert np.all(np.isfinite(sim.body_position("tracker")))


def test_helicopters_attached_under_prefixes_at_start_poses():
    world = load_world("two_buildings")
    sim = Simulation(world)
    np.testing.assert_allclose(sim.body_position("tracker"), world.tracker.start)
    np.testing.assert_allclose(sim.body_position("target"), world.target.start)
    names = [sim.model.body(i).name for i in range(sim.model.nbody)]
    assert names == ["world", "tracker/helicopter", "target/helicopter"]


def test_spec_round_trips_through_xml():
    spec = build_spec(load_world("single_wall"))
    spec.compile()
    xml = spec.to_xml()
    again = mujoco.MjModel.from_xml_string(xml)
    assert again.ngeom == spec.compile().ngeom


def test_sleep_skips_the_static_city_and_never_the_helicopters():
    """Sleep is enabled so that mj_kinematics leaves the static geoms alone (its cost grew
    with the city); the helicopters never sleep, and nothing else changes: the same poses
    and scans, bit for bit, as with sleep disabled."""
    world = load_world("urban_blocks")
    m = build_world(world).model
    assert m.opt.enableflags & mujoco.mjtEnableBit.mjENBL_SLEEP
    assert np.all(m.tree_sleep_policy == mujoco.mjtSleepPolicy.mjSLEEP_NEVER)
    sleeping, awake = Simulation(world, seed=0), Simulation(world, seed=0)
    awake.model.opt.enableflags &= ~int(mujoco.mjtEnableBit.mjENBL_SLEEP)
    for k in range(40):
        # hover still (a sleeping body would freeze), then fly off
        command = np.zeros(3) if k < 30 else np.array([1.5, 0.0, 0.5])
        scans = [sim.step(command, 0.2 if k >= 30 else 0.0) for sim in (sleeping, awake)]
        np.testing.assert_array_equal(scans[0].ranges, scans[1].ranges)
        np.testing.assert_array_equal(sleeping.data.qpos, awake.data.qpos)
        assert sleeping.data.ntree_awake == 2
    assert sleeping.body_position("tracker")[0] - world.tracker.start[0] > 0.5
    # The static geoms sit where the world puts them.
    b = world.buildings[0]
    np.testing.assert_allclose(
        sleeping.data.geom_xpos[m.geom("building0").id], [*b.center, b.size[2] / 2]
    )


def test_simulations_of_one_world_share_its_compilation_not_its_model(monkeypatch):
    from dataclasses import replace

    from aerial_vantage.sim import simulation

    builds = []
    real_build = simulation.build_world
    monkeypatch.setattr(simulation, "build_world", lambda w: builds.append(w.name) or real_build(w))
    simulation.clear_world_cache()
    first = Simulation(load_world("two_buildings"), seed=0)
    again = Simulation(load_world("two_buildings"), seed=0)  # loaded anew: the same content
    assert builds == ["two_buildings"]
    assert again.model is not first.model
    np.testing.assert_array_equal(again.sweep().ranges, first.sweep().ranges)
    # Each has its own model: a change to one reaches no other simulation.
    first.model.geom_size[first.model.geom("building0").id] *= 0.5
    third = Simulation(load_world("two_buildings"), seed=0)
    assert builds == ["two_buildings"]
    np.testing.assert_array_equal(third.model.geom_size, again.model.geom_size)
    np.testing.assert_array_equal(third.sweep().ranges, again.sweep().ranges)
    # Another content compiles; the least recently used world is dropped.
    monkeypatch.setattr(simulation, "WORLD_CACHE_SIZE", 1)
    moved = load_world("two_buildings")
    moved = replace(moved, tracker=replace(moved.tracker, start=(0.0, -20.0, 6.0)))
    Simulation(moved)
    Simulation(load_world("two_buildings"))
    assert builds == ["two_buildings"] * 3
    monkeypatch.setattr(simulation, "WORLD_CACHE_SIZE", 0)
    Simulation(load_world("two_buildings"))
    Simulation(load_world("two_buildings"))
    assert len(builds) == 5
    simulation.clear_world_cache()


def test_the_embree_scene_is_shared_and_gives_the_same_scans():
    from aerial_vantage.sim import simulation

    simulation.clear_world_cache()
    world = load_world("urban_blocks")
    first = Simulation(world, backend="embree")
    again = Simulation(world, backend="embree")
    assert again.caster.scene is first.caster.scene
    np.testing.assert_array_equal(again.sweep().ranges, first.sweep().ranges)
    simulation.clear_world_cache()
    fresh = Simulation(world, backend="embree")
    assert fresh.caster.scene is not first.caster.scene
    np.testing.assert_array_equal(fresh.sweep().ranges, first.sweep().ranges)
