"""Reproduce thesis figs. 5.15/5.16: the vantage tracker climbs over the shorter building.

Runs the vantage and servo trackers on ``two_buildings`` (the target flies just below the
lower roof and turns its corner), prints a table and writes ``fig5_15.png``: a side view
(x-z) and a top view of both paths, and the tracker altitude over steps against the roof.

Usage::

    python scripts/reproduce_fig5_15.py [--steps N] [--seed S] [--out DIR]
"""

from __future__ import annotations

import argparse
from pathlib import Path

from _plotting import TRACKER_COLORS, draw_footprints, lost_spans, output_dir, plt, table

from aerial_vantage.experiment import run_episode
from aerial_vantage.world.geometry import world_boxes
from aerial_vantage.world.world_file import load_world


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=None)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--out", default=".", type=output_dir, help="directory of the figures (created)"
    )
    args = parser.parse_args()
    world = load_world("two_buildings")
    roof = min(b.size[2] for b in world.buildings)
    results = {
        t: run_episode(world, t, steps=args.steps, seed=args.seed) for t in ("vantage", "servo")
    }
    print(table(results.values()))
    print(f"lower roof at {roof:.1f} m")

    fig, axes = plt.subplots(1, 3, figsize=(17, 5.5))
    side, top, alt = axes
    boxes = world_boxes(world)
    for cx, hx, h in zip(boxes.center[:, 0], boxes.half[:, 0], boxes.height, strict=True):
        side.fill([cx - hx, cx + hx, cx + hx, cx - hx], [0, 0, h, h], color="0.8", edgecolor="0.4")
    draw_footprints(top, world)
    tg = results["vantage"].array("target_pos")
    side.plot(tg[:, 0], tg[:, 2], "b-", label="target")
    top.plot(tg[:, 0], tg[:, 1], "b-", label="target")
    for name, r in results.items():
        tr = r.array("tracker_pos")
        c = TRACKER_COLORS[name]
        side.plot(tr[:, 0], tr[:, 2], "o", color=c, ms=2.5, label=name)
        top.plot(tr[:, 0], tr[:, 1], "o", color=c, ms=2.5, label=name)
        alt.plot(tr[:, 2], color=c, label=f"{name} altitude")
        lost_spans(alt, r, c)
    alt.axhline(roof, color="0.3", ls="--", label="lower roof")
    side.set(title="side view (x-z)", xlabel="x (m)", ylabel="z (m)", ylim=(0, 40))
    top.set_title("top view")
    alt.set(title="tracker altitude (lost steps shaded)", xlabel="step", ylabel="z (m)")
    for ax in axes:
        ax.legend(fontsize=8)
    fig.tight_layout()
    out = Path(args.out) / "fig5_15.png"
    fig.savefig(out, dpi=110)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
