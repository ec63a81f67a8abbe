"""Reproduce thesis fig. 5.14: visual servo vs the vantage tracker in an urban block.

Runs both trackers on ``urban_blocks`` (same target path, same start), prints a table and
writes ``fig5_14.png``: (a) servo and (b) vantage paths in a top view, (c) the SDE (shortest
distance from the target estimate to an escape surface) and (d) the vantage risk Φ over
steps, with the steps where the target was lost shaded.

Usage::

    python scripts/reproduce_fig5_14.py [--steps N] [--seed S] [--out DIR]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from _plotting import TRACKER_COLORS, draw_footprints, lost_spans, output_dir, plt, table

from aerial_vantage.experiment import run_episode
from aerial_vantage.world.world_file import load_world


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=None)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--out", default=".", type=output_dir, help="directory of the figures (created)"
    )
    args = parser.parse_args()
    world = load_world("urban_blocks")
    results = {
        t: run_episode(world, t, steps=args.steps, seed=args.seed) for t in ("servo", "vantage")
    }
    print(table(results.values()))

    fig, axes = plt.subplots(2, 2, figsize=(12, 10))
    for ax, name, tag in ((axes[0, 0], "servo", "(a)"), (axes[0, 1], "vantage", "(b)")):
        r = results[name]
        draw_footprints(ax, world)
        tg, tr = r.array("target_pos"), r.array("tracker_pos")
        ax.plot(tg[:, 0], tg[:, 1], "b-", lw=1.5, label="target")
        ax.plot(tr[:, 0], tr[:, 1], ":", color=TRACKER_COLORS[name], lw=2, label=f"{name} tracker")
        lost = ~r.array("visible")
        ax.plot(tr[lost, 0], tr[lost, 1], "rx", ms=4, label="target not visible")
        ax.plot(*tr[0, :2], "ks", ms=6)
        ax.set_title(f"{tag} {name}: visible {100 * r.metrics['visible_fraction']:.0f}%")
        ax.legend(loc="upper left", fontsize=8)
    ax = axes[1, 0]
    for name, r in results.items():
        ax.plot(r.array("sde"), color=TRACKER_COLORS[name], label=name)
        lost_spans(ax, r, TRACKER_COLORS[name])
    ax.set(title="(c) SDE", xlabel="step", ylabel="SDE (m)")
    ax.legend()
    ax = axes[1, 1]
    risk = results["vantage"].array("risk")
    ax.plot(np.where(np.isfinite(risk), risk, np.nan), color=TRACKER_COLORS["vantage"])
    ax.set(title="(d) vantage risk Φ", xlabel="step", ylabel="Φ (s)")
    fig.tight_layout()
    out = Path(args.out) / "fig5_14.png"
    fig.savefig(out, dpi=110)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
