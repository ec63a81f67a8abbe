"""Warnings for episodes that are bound to fly, or flew, the same: worlds in which no random
source depends on the seed (a waypoint target, a clean laser), the same drawn world twice in
a suite family, and two rows with the same trajectory digest.

Main names: :func:`seed_free_worlds`, :func:`identical_worlds` (before a run),
:func:`identical_rows` (after it).
"""

from __future__ import annotations

import dataclasses
from collections import defaultdict
from collections.abc import Sequence
from typing import Any

from aerial_vantage.config import WorldConfig
from aerial_vantage.experiment.jobs import STATUS_OK, world_hash


def _seed_free(world: WorldConfig) -> bool:
    """No random source of the simulation depends on its seed in this world (the laser's
    noise, the target's motion, random movers' goals, own-pose noise)."""
    s, tr = world.sensor, world.tracker
    return (
        s.noise_sigma == 0
        and s.dropout == 0
        and world.target.motion == "waypoints"
        and not any(m.motion == "random" for m in world.movers)
        and tr.odometry_sigma == 0
        and tr.odometry_drift == 0
    )


def identical_worlds(family: str, worlds: Sequence[WorldConfig]) -> list[str]:
    """Warnings for the episodes of a suite family that are bound to be identical: the same
    drawn world (up to its name and description) and no random source left to the seed."""
    seen: dict[str, str] = {}
    out = []
    for w in worlds:
        if not _seed_free(w):
            continue
        key = world_hash(dataclasses.replace(w, name="x", description=""))
        if key in seen:
            out.append(
                f"family {family!r}: episodes {seen[key]} and {w.name} are the same world "
                "with no noise and a waypoint target: they will fly the same"
            )
        else:
            seen[key] = w.name
    return out


def seed_free_worlds(worlds: Sequence[WorldConfig], seeds: Sequence[int]) -> list[str]:
    """Warnings for a batch that runs several seeds of a world in which no random source
    depends on the seed (a waypoint target, a clean laser): its episodes will be identical."""
    if len(seeds) < 2:
        return []
    return [
        f"world {w.name!r}: a waypoint target and a clean laser (no noise_sigma, no dropout): "
        f"its {len(seeds)} seeds will fly the same episode"
        for w in worlds
        if _seed_free(w)
    ]


def identical_rows(rows: Sequence[dict[str, Any]]) -> list[str]:
    """Warnings for two episodes that flew exactly the same (the same trajectory digest) with
    one tracker: in a suite, two episodes of one family; in a batch, two seeds of one world."""
    groups: dict[tuple[str, str, str], list[str]] = defaultdict(list)
    for r in rows:
        if r.get("status") == STATUS_OK and r.get("trajectory_digest"):
            family = r.get("family") or ""
            label = str(r["world"]) if family else f"seed {r['seed']}"
            group = family or f"world {r['world']}"
            groups[(str(group), str(r["tracker"]), str(r["trajectory_digest"]))].append(label)
    return [
        f"{group}, tracker {tracker!r}: {', '.join(labels)} flew identical trajectories: "
        "the seed changed nothing"
        for (group, tracker, _), labels in groups.items()
        if len(labels) > 1
    ]
