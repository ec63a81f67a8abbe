"""The Python API: the package's exports, the README's custom tracker, run --tracker-class,
and trackers added by installed packages through the aerial_vantage.trackers entry points."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

import aerial_vantage
from aerial_vantage.errors import UserError
from aerial_vantage.tracking.registry import (
    ENTRY_POINT_GROUP,
    available_trackers,
    make_tracker,
    plugin_trackers,
)

README = Path(__file__).resolve().parent.parent / "README.md"


def cli(*args: str, pythonpath: Path | None = None, cwd=None) -> subprocess.CompletedProcess:
    env = dict(os.environ)
    if pythonpath is not None:
        env["PYTHONPATH"] = os.pathsep.join(
            [str(pythonpath), *filter(None, [env.get("PYTHONPATH")])]
        )
    return subprocess.run(
        [sys.executable, "-m", "aerial_vantage", *args],
        capture_output=True,
        text=True,
        env=env,
        cwd=cwd,
        timeout=300,
    )


def test_every_export_resolves():
    from aerial_vantage import (  # noqa: F401 - the names the README promises
        Perception,
        Simulation,
        Tracker,
        TrackerOutput,
        load_world,
        make_tracker,
        run_episode,
    )

    for name in aerial_vantage.__all__:
        assert getattr(aerial_vantage, name) is not None
    assert set(aerial_vantage.__all__) <= set(dir(aerial_vantage))
    with pytest.raises(AttributeError):
        _ = aerial_vantage.no_such_name


def readme_tracker() -> str:
    """The README's custom tracker (the Python block that defines ``class Follow``)."""
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)
    return next(b for b in blocks if "class Follow" in b)


def test_readme_custom_tracker_runs_in_python_and_from_the_cli(tmp_path):
    code = readme_tracker()
    assert len(code[code.index("class Follow") : code.index("if __name__")].splitlines()) <= 12
    (tmp_path / "follow.py").write_text(code.replace("steps=100", "steps=5"))
    proc = subprocess.run(
        [sys.executable, "follow.py"], capture_output=True, text=True, cwd=tmp_path, timeout=300
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("two_buildings / follow / seed 0:")
    m = tmp_path / "m.json"
    proc = cli(
        "run",
        "two_buildings",
        "--tracker-class",
        "follow:Follow",
        "--steps",
        "5",
        "--metrics",
        str(m),
        pythonpath=tmp_path,
    )
    assert proc.returncode == 0, proc.stderr
    assert json.loads(m.read_text())["tracker"] == "follow"


@pytest.mark.parametrize(
    ("args", "fragment"),
    [
        (
            ["--tracker-class", "no_such_module:X"],
            "--tracker-class no_such_module:X: cannot import",
        ),
        (["--tracker-class", "json"], "--tracker-class: expected MODULE:CLASS"),
        (["--tracker-class", "json:dumps"], "expected a class with from_params"),
        (["--tracker-class", "json:JSONDecoder", "--tracker", "servo"], "drop --tracker"),
        (["--tracker", "nope"], "unknown tracker 'nope'"),
    ],
)
def test_run_tracker_class_errors_are_one_line(args, fragment):
    proc = cli("run", "single_wall", "--steps", "2", *args)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and fragment in lines[0], proc.stderr


PLUGIN = '''
import numpy as np
from aerial_vantage import TrackerOutput


class Hover:
    """Hold still (a plugin tracker)."""

    name, planar = "hover", False

    @classmethod
    def from_params(cls, context, params):
        return cls()

    def reset(self):
        pass

    def act(self, scene, dt):
        return TrackerOutput(np.zeros(3))
'''


@pytest.fixture
def plugin_dir(tmp_path, monkeypatch):
    """An installed package with one ``aerial_vantage.trackers`` entry point: a module and
    its ``.dist-info`` on sys.path, as pip leaves them."""
    (tmp_path / "hover_plugin.py").write_text(PLUGIN)
    info = tmp_path / "hover_plugin-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: hover-plugin\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(f"[{ENTRY_POINT_GROUP}]\nhover = hover_plugin:Hover\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    return tmp_path


def test_an_installed_package_adds_a_tracker_by_name(plugin_dir):
    from aerial_vantage.experiment.episode import tracker_context
    from aerial_vantage.world.world_file import load_world

    assert plugin_trackers() == {"hover": "hover_plugin:Hover"}
    assert available_trackers()["hover"] == "hover_plugin:Hover"
    world = load_world("single_wall")
    tracker = make_tracker("hover", tracker_context(world, world.sensor))
    assert type(tracker).__name__ == "Hover"
    proc = cli("run", "single_wall", "--tracker", "hover", "--steps", "3", pythonpath=plugin_dir)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("single_wall / hover / seed 0:")
    listing = cli("trackers", pythonpath=plugin_dir).stdout
    assert "hover (3-D, installed: hover_plugin:Hover): Hold still (a plugin tracker)" in listing


def test_a_plugin_cannot_replace_a_built_in_tracker(plugin_dir):
    info = next(plugin_dir.glob("*.dist-info"))
    (info / "entry_points.txt").write_text(f"[{ENTRY_POINT_GROUP}]\nservo = hover_plugin:Hover\n")
    assert available_trackers()["servo"] == "aerial_vantage.tracking.servo:ServoTracker"


def test_unknown_tracker_lists_the_known_ones():
    from aerial_vantage.experiment.episode import tracker_context
    from aerial_vantage.world.world_file import load_world

    world = load_world("single_wall")
    with pytest.raises(UserError, match="unknown tracker 'nope'; expected one of .*vantage"):
        make_tracker("nope", tracker_context(world, world.sensor))
