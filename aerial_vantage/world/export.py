"""A world's compiled MuJoCo scene as MJCF (``aerial-vantage export WORLD --mjcf OUT.xml``).

The XML is MuJoCo's own (``MjSpec.to_xml`` of the compiled world spec): the ground, the
static boxes, the lights and cameras, and both helicopters attached under ``tracker/`` and
``target/``, at their start poses. ``mujoco.MjModel.from_xml_path`` loads it back with the
same bodies, geoms and joints, so MuJoCo's viewer and other MuJoCo tools can open a world.
"""

from __future__ import annotations

from pathlib import Path

from aerial_vantage.config import WorldConfig
from aerial_vantage.world.builder import build_world


def world_mjcf(world: WorldConfig) -> str:
    """The MJCF text of ``world``'s compiled scene."""
    built = build_world(world)
    xml: str = built.spec.to_xml()
    return xml


def export_mjcf(world: WorldConfig, path: str | Path) -> Path:
    """Write :func:`world_mjcf` of ``world`` to ``path`` (UTF-8) and return it."""
    out = Path(path)
    out.write_text(world_mjcf(world), encoding="utf-8")
    return out
