"""The episode runner: determinism, metrics, the tracker never sees ground truth."""

from __future__ import annotations

import numpy as np
import pytest

from aerial_vantage.experiment import run_episode
from aerial_vantage.experiment.metrics import episode_metrics, loss_runs
from aerial_vantage.perception.scene import LocalScene
from aerial_vantage.tracking.base import TrackerOutput


def test_loss_runs_counts_transitions_and_lengths():
    v = np.array([1, 1, 0, 0, 1, 0, 1, 1, 0, 0, 0], dtype=bool)
    times, lengths, first = loss_runs(v)
    assert times == 3
    assert lengths == [2, 1, 3]
    assert first == 2
    assert loss_runs(np.ones(5, bool)) == (0, [], None)
    # never seen is not "lost": no visible -> not-visible transition
    assert loss_runs(np.zeros(4, bool)) == (0, [], None)


def test_metrics_of_no_steps_are_defined():
    m = episode_metrics([])
    assert m["steps"] == 0 and m["visible_fraction"] == 0.0 and m["first_loss_step"] is None


@pytest.mark.parametrize("dynamics", ["dynamic", "point"])
def test_same_world_and_seed_give_identical_trajectories(dynamics):
    a = run_episode("urban_blocks", "servo", steps=25, seed=3, dynamics=dynamics)
    b = run_episode("urban_blocks", "servo", steps=25, seed=3, dynamics=dynamics)
    for name in ("tracker_pos", "target_pos", "command", "visible", "detected"):
        np.testing.assert_array_equal(a.array(name), b.array(name))
    assert {k: v for k, v in a.metrics.items() if k != "step_ms_median"} == {
        k: v for k, v in b.metrics.items() if k != "step_ms_median"
    }


def test_metrics_match_the_records():
    r = run_episode("two_buildings", "servo", steps=30, seed=0)
    visible = r.array("visible")
    assert r.metrics["steps"] == 30 == len(r.records)
    assert r.metrics["visible_steps"] == int(visible.sum())
    assert r.metrics["max_tracker_altitude"] == pytest.approx(r.array("tracker_pos")[:, 2].max())
    assert r.metrics["step_ms_median"] > 0


class SpyTracker:
    """Records what a tracker is given."""

    name = "spy"
    planar = False

    def __init__(self):
        self.scenes: list[LocalScene] = []

    def reset(self):
        self.scenes.clear()

    def act(self, scene, dt):
        self.scenes.append(scene)
        return TrackerOutput(np.zeros(3))


def test_tracker_receives_only_the_local_scene():
    spy = SpyTracker()
    run_episode("single_wall", spy, steps=5, seed=0)
    assert len(spy.scenes) == 5
    for scene in spy.scenes:
        assert isinstance(scene, LocalScene)
        # nothing in the scene is a MuJoCo object
        for value in vars(scene).values():
            assert "mujoco" not in type(value).__module__


@pytest.mark.parametrize(
    ("params", "message"),
    [
        ({"newton_steps": 2.5}, "must be an integer"),
        ({"azimuth": 3}, "must be a string"),
        ({"sigma": "wide"}, "must be a number"),
        ({"standoff": True}, "must be a number"),
        ({"no_such": 1}, "unknown parameter 'no_such'"),
    ],
)
def test_tracker_parameters_are_checked_by_type(params, message):
    from aerial_vantage.errors import UserError
    from aerial_vantage.tracking import make_tracker
    from aerial_vantage.tracking.registry import TrackerContext

    with pytest.raises(UserError, match=message):
        make_tracker("vantage", TrackerContext(max_speed=3.0), params)
    assert (
        make_tracker(
            "vantage", TrackerContext(max_speed=3.0), {"newton_steps": 2.0}
        ).params.newton_steps
        == 2
    )


def test_planar_tracker_episode_skips_the_3d_planes(monkeypatch):
    from aerial_vantage.perception import pipeline
    from aerial_vantage.perception.scene import GAP_OCCLUSION

    calls = []
    real = pipeline.occlusion_planes
    monkeypatch.setattr(pipeline, "occlusion_planes", lambda *a: calls.append(1) or real(*a))

    class GapCounter:
        def __init__(self):
            self.gaps, self.ready = [], []

        def start(self, world, info):
            pass

        def step(self, record, scan, scene, output):
            self.ready.append(scene.volumetric_ready)
            self.gaps.append(int(np.count_nonzero(scene.planar.gaps.kind == GAP_OCCLUSION)))

        def finish(self, result):
            pass

    counter = GapCounter()
    result = run_episode("maze", "vantage2d", steps=6, seed=0, observers=[counter])
    assert calls == [] and counter.ready == [False] * 6
    assert [r.n_planes for r in result.records] == counter.gaps
    assert max(counter.gaps) > 0
    # A 3-D tracker's scene is computed before it plans.
    run_episode("maze", "servo", steps=2, seed=0)
    assert len(calls) == 2
