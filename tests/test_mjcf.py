"""MuJoCo conventions: the helicopter's scene.xml, and worlds exported as MJCF."""

from __future__ import annotations

import os
import subprocess
import sys

import mujoco
import numpy as np

from aerial_vantage.world.builder import build_world, helicopter_path
from aerial_vantage.world.world_file import load_world


def test_helicopter_scene_compiles_and_steps_onto_its_floor():
    scene = helicopter_path().parent / "scene.xml"
    model = mujoco.MjModel.from_xml_path(str(scene))
    heli = mujoco.MjModel.from_xml_path(str(helicopter_path()))
    assert model.ngeom == heli.ngeom + 1 and model.geom("floor").type == mujoco.mjtGeom.mjGEOM_PLANE
    assert model.nlight == 1 and model.nbody == heli.nbody
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("hover").id)
    assert data.qpos[2] == 1.5
    for _ in range(1000):  # 2 s: it drops and rests on the hull sphere
        mujoco.mj_step(model, data)
    assert all(w.number == 0 for w in data.warning)
    hull = model.geom("hull").size[0]
    assert abs(data.body("helicopter").xpos[2] - hull) < 0.01


def test_export_writes_mjcf_that_mujoco_loads_back(tmp_path):
    out = tmp_path / "two_buildings.xml"
    proc = subprocess.run(
        [sys.executable, "-m", "aerial_vantage", "export", "two_buildings", "--mjcf", str(out)],
        capture_output=True,
        text=True,
        env=dict(os.environ),
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith(f"{out}: two_buildings as MJCF, 3 bodies")
    loaded = mujoco.MjModel.from_xml_path(str(out))
    built = build_world(load_world("two_buildings")).model
    for size in ("nbody", "ngeom", "njnt", "nq", "nsite", "nlight", "ncam"):
        assert getattr(loaded, size) == getattr(built, size), size
    names = [built.geom(i).name for i in range(built.ngeom)]
    assert [loaded.geom(i).name for i in range(loaded.ngeom)] == names
    # MuJoCo writes numbers with 6 significant digits (the tail boom's fromto -> size).
    np.testing.assert_allclose(loaded.geom_size, built.geom_size, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(loaded.geom_pos, built.geom_pos, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(loaded.qpos0, built.qpos0, rtol=1e-6)
    assert loaded.opt.timestep == built.opt.timestep
    data = mujoco.MjData(loaded)
    mujoco.mj_step(loaded, data)
    assert all(w.number == 0 for w in data.warning)


def test_export_refuses_a_bad_path(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "aerial_vantage", "export", "two_buildings", "--mjcf", "w.json"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=120,
    )
    assert proc.returncode == 2 and "--mjcf: expected a path ending in .xml" in proc.stderr
    assert list(tmp_path.iterdir()) == []
