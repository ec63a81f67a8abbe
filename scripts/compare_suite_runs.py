"""Compare two suite runs episode by episode: the same tracker under two settings.

Two ``aerial-vantage suite`` output directories drawn from the same suite (same seeds, so the
same worlds) but run with different settings (``--perception target_filter=kalman`` in one,
say) are paired by (family, world, seed) for each tracker present in both; per family and
pooled, the table gives each run's mean visible %, the paired difference B - A in
percentage points with its 95 % bootstrap CI (BCa, as the suite's summary), the W/T/L counts
of episodes with more / equal / fewer visible steps in B, and the two-sided Wilcoxon
signed-rank p.

    python scripts/compare_suite_runs.py A_DIR B_DIR [--trackers vantage servo]
        [--tracker-b 'vantage[heading_accel=1.0]'] [--labels centroid kalman]
"""

from __future__ import annotations

import argparse
import csv
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from aerial_vantage.experiment.suite_stats import labelled_rng, pair_rows

Key = tuple[str, str, str, str]
"""(tracker as results.csv names it -- a variant with its parameters --, family, world, seed)."""


def ok_rows(directory: Path) -> dict[Key, dict[str, str]]:
    """A run's ok episodes by :data:`Key`."""
    with open(directory / "results.csv", newline="") as f:
        return {
            (row["tracker"], row["family"], row["world"], row["seed"]): row
            for row in csv.DictReader(f)
            if row["status"] == "ok"
        }


def compare(
    a: dict[Key, dict[str, str]],
    b: dict[Key, dict[str, str]],
    tracker_a: str,
    tracker_b: str,
) -> list[dict[str, Any]]:
    """Per family (and ``"pooled"``): n, mean visible % of A and B, and B paired against A
    (:func:`~aerial_vantage.experiment.suite_stats.pair_rows`, as the suite's summary pairs a
    tracker with its reference)."""
    by_family: dict[str, list[tuple[dict[str, str], dict[str, str]]]] = defaultdict(list)
    for (tracker, family, world, seed), row_a in sorted(a.items()):
        row_b = b.get((tracker_b, family, world, seed))
        if tracker == tracker_a and row_b is not None:
            by_family[family].append((row_b, row_a))
    groups = dict(by_family)
    groups["pooled"] = [p for ps in by_family.values() for p in ps]
    rows = []
    for family, pairs in groups.items():
        if not pairs:
            continue
        paired = pair_rows(pairs, tracker_a, labelled_rng(0, family, tracker_a, tracker_b))
        rows.append(
            {
                "family": family,
                "n": len(pairs),
                "a": float(np.mean(paired.reference_pct)),
                "b": float(np.mean(paired.tracker_pct)),
                "delta": paired.diff_pp,
                "wtl": (paired.wins, paired.ties, paired.losses),
                "p": paired.p,
            }
        )
    return rows


def markdown(rows: list[dict[str, Any]], label_a: str, label_b: str, tracker: str) -> str:
    """The comparison as a markdown table."""
    lines = [
        f"| family | n | {tracker} {label_a} % | {tracker} {label_b} % | "
        f"Δ {label_b} - {label_a} pp [95 % CI] | W/T/L | p |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        e = r["delta"]
        lines.append(
            f"| {r['family']} | {r['n']} | {r['a']:.1f} | {r['b']:.1f} | "
            f"{e.mean:+.1f} [{e.lo:+.1f}, {e.hi:+.1f}] | {'/'.join(map(str, r['wtl']))} | "
            f"{r['p']:.2g} |"
        )
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("a", type=Path, help="the first suite output directory (A)")
    parser.add_argument("b", type=Path, help="the second (B)")
    parser.add_argument("--trackers", nargs="+", default=["vantage"], help="trackers in A")
    parser.add_argument(
        "--tracker-b", help="the tracker in B to pair with (default: the same name as in A)"
    )
    parser.add_argument("--labels", nargs=2, default=["A", "B"], help="names of the two runs")
    args = parser.parse_args()
    a, b = ok_rows(args.a), ok_rows(args.b)
    for tracker in args.trackers:
        rows = compare(a, b, tracker, args.tracker_b or tracker)
        print(markdown(rows, *args.labels, tracker))
        print()


if __name__ == "__main__":
    main()
