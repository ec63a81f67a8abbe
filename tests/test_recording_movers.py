"""The objects the detector tracks besides the target (``LocalScene.movers``), recorded: the
velocity arrows of the clearance's moving frames, where a reviewer sees why the tracker
moved off."""

from __future__ import annotations

from aerial_vantage.experiment import run_episode
from aerial_vantage.recording import RerunRecorder
from aerial_vantage.recording.readback import read_recording


class _Scenes:
    """Keeps each step's scene (an episode observer)."""

    def __init__(self) -> None:
        self.movers: list[int] = []

    def start(self, *args, **kwargs) -> None:
        pass

    def step(self, record, scan, scene, output) -> None:
        self.movers.append(len(scene.movers))

    def finish(self, result) -> None:
        pass


def test_the_tracked_movers_are_recorded_as_velocity_arrows_while_tracked(tmp_path):
    path = tmp_path / "crowd.rrd"
    scenes = _Scenes()
    run_episode("crowd", "servo", steps=30, seed=0, observers=[RerunRecorder(path), scenes])
    tracked = [k for k, n in enumerate(scenes.movers) if n]
    assert tracked, "the crowd's target-sized movers are tracked within 30 steps"
    c = read_recording(path)
    assert "Arrows3D:vectors" in c.components["/world/perception/movers"]
    assert set(tracked) <= set(c.steps["/world/perception/movers"])
