"""The sub-commands about world files: ``export`` (a world's MuJoCo scene as MJCF),
``worlds`` (the bundled worlds) and ``generate`` (a procedurally generated world file).

Main names: :func:`register` (``export``, ``worlds``), :func:`cmd_export`,
:func:`cmd_worlds`, :func:`register_generate` / :func:`cmd_generate` (``generate``).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path
from typing import Any

from aerial_vantage import bounds
from aerial_vantage.argtypes import int_in, output_path, probe_directory, seed_arg
from aerial_vantage.errors import UserError
from aerial_vantage.world.world_writer import world_to_toml

# ---------------------------------------------------------------------------------- worlds


def cmd_worlds(args: argparse.Namespace) -> int:
    from aerial_vantage.world.world_file import bundled_worlds, load_world

    for name, path in sorted(bundled_worlds().items()):
        world = load_world(str(path))
        print(f"{name:<24} {world.description}")
    return 0


# ---------------------------------------------------------------------------------- export


def cmd_export(args: argparse.Namespace) -> int:
    """Write a world's compiled MuJoCo scene as MJCF."""
    import mujoco

    from aerial_vantage.world.export import export_mjcf
    from aerial_vantage.world.world_file import load_world

    out = output_path(args.mjcf, "--mjcf", (".xml",))
    world = load_world(args.world)
    export_mjcf(world, out)
    model = mujoco.MjModel.from_xml_path(str(out))
    print(
        f"{out}: {world.name} as MJCF, {model.nbody} bodies, {model.ngeom} geoms, "
        f"{model.njnt} joints (open it with `python -m mujoco.viewer --mjcf {out}`)"
    )
    return 0


# ---------------------------------------------------------------------------------- parser


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``export`` and ``worlds`` sub-commands."""
    export = sub.add_parser(
        "export",
        help="write a world's MuJoCo scene as MJCF",
        description="Build WORLD and write its compiled MuJoCo scene (ground, buildings, "
        "walls, both helicopters at their start poses) as MJCF that MuJoCo loads back.",
    )
    export.add_argument("world", help="bundled world name or path to a .toml file")
    export.add_argument("--mjcf", required=True, metavar="OUT.xml", help="the MJCF file to write")
    export.set_defaults(func=cmd_export)

    worlds = sub.add_parser(
        "worlds",
        help="list the bundled worlds",
        description="List the bundled worlds with their descriptions.",
    )
    worlds.set_defaults(func=cmd_worlds)


# ---------------------------------------------------------------------------------- generate


def cmd_generate(args: argparse.Namespace) -> int:
    """``aerial-vantage generate``: a generated world as a world file (or on stdout)."""
    from aerial_vantage.world.generator import generate_world

    out = None
    if args.out is not None:
        out = Path(args.out)
        if out.suffix.lower() != ".toml":
            raise UserError(f"--out: expected a path ending in .toml, got {args.out!r}")
        if not out.parent.exists():
            raise UserError(f"--out: directory {str(out.parent)!r} does not exist")
        if out.exists() and not args.force:
            raise UserError(f"--out: {args.out!r} exists; pass --force to overwrite it")
        probe_directory(out.parent, "--out")
    if args.name is not None:
        bounds.check_name(args.name, "--name")
    opts: dict[str, Any] = {}
    if args.blocks is not None:
        opts["blocks"] = tuple(args.blocks)
    if args.legs is not None:
        opts["legs"] = args.legs
    world = generate_world(args.seed, **opts)
    if args.name is not None:
        world = dataclasses.replace(world, name=args.name)
    text = f"# aerial-vantage generate --seed {args.seed}\n" + world_to_toml(world)
    if out is None:
        sys.stdout.write(text)
        return 0
    out.write_text(text, encoding="utf-8")
    n_b, n_w = len(world.buildings), len(world.target.waypoints)
    print(f"{out}: {world.name}, {n_b} buildings, {n_w} waypoints, {world.steps} steps")
    return 0


def register_generate(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add the ``generate`` sub-command."""
    p = subparsers.add_parser(
        "generate",
        help="write a procedurally generated world file",
        description="Generate a city with a target path that turns corners, and write it as a "
        "world file (it loads back exactly, so runs can be repeated and shared).",
    )
    p.add_argument("--seed", type=seed_arg, required=True, help="seed of the world")
    p.add_argument("--out", metavar="PATH.toml", help="file to write (default: stdout)")
    p.add_argument("--name", help="world name (default generated_<seed>)")
    p.add_argument(
        "--blocks",
        type=int_in(3, bounds.MAX_GENERATE_BLOCKS, "blocks per side"),
        nargs=2,
        metavar=("NX", "NY"),
        help="blocks along x and y (each >= 3; default 5 5)",
    )
    p.add_argument(
        "--legs",
        type=int_in(1, bounds.MAX_LEGS, "legs"),
        help="straight legs of the target path (default 5)",
    )
    p.add_argument("--force", action="store_true", help="overwrite --out if it exists")
    p.set_defaults(func=cmd_generate)
    return p
