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

from aerial_vantage.experiment.suite_stats import _rng, mean_ci, wilcoxon_p


def tracker_label(row: dict[str, str]) -> str:
    """The tracker as the suite's summary names it: a variant's name carries its parameters
    (``vantage[heading_accel=0.5]``)."""
    return row["tracker"]


def visible(directory: Path) -> dict[tuple[str, str, str, str], float]:
    """Visible % by (tracker label, family, world, seed) of a run's ok episodes."""
    out: dict[tuple[str, str, str, str], float] = {}
    with open(directory / "results.csv", newline="") as f:
        for row in csv.DictReader(f):
            if row["status"] == "ok":
                key = (tracker_label(row), row["family"], row["world"], row["seed"])
                out[key] = 100.0 * float(row["visible_fraction"])
    return out


def compare(
    a: dict[tuple[str, str, str, str], float],
    b: dict[tuple[str, str, str, str], float],
    tracker_a: str,
    tracker_b: str,
) -> list[dict[str, Any]]:
    """Per family (and ``"pooled"``): n, mean visible % of A and B, the mean of B - A with
    its CI, W/T/L and p."""
    by_family: dict[str, list[tuple[float, float]]] = defaultdict(list)
    for (tracker, family, world, seed), va in sorted(a.items()):
        vb = b.get((tracker_b, family, world, seed))
        if tracker == tracker_a and vb is not None:
            by_family[family].append((va, vb))
    rows = []
    groups = dict(by_family)
    groups["pooled"] = [p for ps in by_family.values() for p in ps]
    for family, pairs in groups.items():
        if not pairs:
            continue
        va_, vb_ = np.array(pairs).T
        d = vb_ - va_
        ci = mean_ci(d, _rng(0, family, tracker_a, tracker_b), 0.95, 9999)
        rows.append(
            {
                "family": family,
                "n": len(pairs),
                "a": float(va_.mean()),
                "b": float(vb_.mean()),
                "delta": ci,
                "wtl": (int((d > 1e-9).sum()), int((abs(d) <= 1e-9).sum()), int((d < -1e-9).sum())),
                "p": wilcoxon_p(d),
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
    a, b = visible(args.a), visible(args.b)
    for tracker in args.trackers:
        rows = compare(a, b, tracker, args.tracker_b or tracker)
        print(markdown(rows, *args.labels, tracker))
        print()


if __name__ == "__main__":
    main()
