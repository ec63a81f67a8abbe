"""The static world: world files, their geometry, the procedural city generator and the
static mesh.

``world_file``   finding, reading and validating world files (``load_world``, ``parse_world``)
``world_tables`` one parser per table of a world file
``table_reader`` typed values of one TOML table, errors naming file and dotted key
``world_writer`` ``world_to_toml``, the inverse of ``parse_world``
``geometry``     box obstacles as arrays; point / segment tests; footprints (numpy, shapely)
``generator``    ``[generator]`` cities and whole generated worlds (section 5.5.2)
``mesh``         the trimesh of all obstacles, footprints and planar sections

The schema (the frozen dataclasses) is :mod:`aerial_vantage.config`, below this package.

Names are imported on first use (PEP 562), so that loading a world file does not pay for
importing trimesh.
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "ObstacleBoxes": "geometry",
    "obstacle_boxes": "geometry",
    "world_boxes": "geometry",
    "box_corners": "geometry",
    "footprint_polygons": "geometry",
    "points_in_boxes": "geometry",
    "segments_hit_boxes": "geometry",
    "segment_clearance": "geometry",
    "CITY_KINDS": "generator",
    "WorldOptions": "generator",
    "block_centers": "generator",
    "city_from_config": "generator",
    "generate_city": "generator",
    "generate_world": "generator",
    "street_lines": "generator",
    "boxes_mesh": "mesh",
    "footprints": "mesh",
    "planar_section": "mesh",
    "static_mesh": "mesh",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name not in _EXPORTS:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(f"{__name__}.{_EXPORTS[name]}"), name)


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
