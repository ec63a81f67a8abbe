"""Measure the range-only target detector (aerial_vantage.perception.detector) on real scans.

Scans come from servo episodes of the given worlds (every ``--every``-th control step); each
is scored against its ground-truth labels (``RangeScan.target_mask``, never read by the
detector). Per world:

- recall: scans where the oracle sees the target and a candidate is the target (half of its
  rays or more on it), over the scans where the oracle sees it;
- precision: candidates that are the target over all candidates;
- associated: the candidate TrackConfirmation takes, gated against a nearest-neighbour
  prediction (the last associated centroid, its covariance growing at the target's speed
  bound from 0.5 m), and how often that was not the target;
- detector and perception ms per scan (medians, measured alternately on the same scans).

    python scripts/measure_detector.py urban_blocks crowd [--steps 150] [--every 3]

With ``--episodes TRACKER ...`` the detector is measured wired instead: each world and
tracker flies one episode with ``[sensor] detector = "oracle"`` and one with ``"cluster"``
(the same seed), and a Markdown table gives the visible % of both, their difference (pp), the
cluster episode's detection metrics (recall, precision, false-track steps, time on a wrong
object) and the median perception time per step of both (the detector is part of it):

    python scripts/measure_detector.py urban_blocks crowd --episodes servo vantage --steps 200
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

from aerial_vantage.experiment import run_episode
from aerial_vantage.perception import TrackerState
from aerial_vantage.perception.candidates import detect_clusters
from aerial_vantage.perception.confirmation import TrackConfirmation
from aerial_vantage.perception.pipeline import Perception
from aerial_vantage.world.world_file import load_world


class _Scans:
    """Keeps every ``every``-th scan with the tracker's state and the target's true start."""

    def __init__(self, every: int) -> None:
        self.every, self.kept = every, []

    def start(self, world, info) -> None:
        self.target_start = np.asarray(world.target.start, dtype=np.float64)

    def step(self, record, scan, scene, output) -> None:
        if record.step % self.every == 0:
            state = TrackerState(
                np.asarray(record.tracker_pos), np.asarray(record.tracker_vel), 0.0, record.time
            )
            self.kept.append((scan, state))

    def finish(self, result) -> None:
        pass


def measure(world: str, steps: int, every: int, seed: int = 0) -> dict[str, float]:
    """The numbers of the module docstring for one world."""
    scans = _Scans(every)
    run_episode(world, "servo", steps=steps, seed=seed, observers=[scans])
    speed = load_world(world).target.max_speed
    seen = hit = n_cand = n_true = taken = wrong = 0
    det_ms, per_ms = [], []
    confirm, perception = TrackConfirmation(), Perception()
    predicted, last_time = scans.target_start, scans.kept[0][1].time if scans.kept else 0.0
    for scan, state in scans.kept:
        t0 = time.perf_counter()
        d = detect_clusters(scan)
        t1 = time.perf_counter()
        perception(scan, state)
        t2 = time.perf_counter()
        det_ms.append((t1 - t0) * 1e3)
        per_ms.append((t2 - t1) * 1e3)
        truth = scan.target_mask
        is_target = np.array(
            [(d.mask(k) & truth).sum() * 2 >= d.n_rays[k] for k in range(len(d))], dtype=bool
        )
        n_cand += len(d)
        n_true += int(is_target.sum())
        if truth.any():
            seen += 1
            hit += bool(is_target.any())
        spread = 0.5 + speed * (state.time - last_time)
        a = confirm.update(d, predicted, spread**2 * np.eye(3))
        if a.index >= 0:
            predicted, last_time = d.centroid[a.index], state.time
            taken += 1
            wrong += not is_target[a.index]
    return {
        "scans": len(scans.kept),
        "seen": seen,
        "recall": hit / max(seen, 1),
        "precision": n_true / max(n_cand, 1),
        "candidates_per_scan": n_cand / max(len(scans.kept), 1),
        "associated": taken,
        "associated_wrong": wrong,
        "detector_ms": float(np.median(det_ms)) if det_ms else float("nan"),
        "perception_ms": float(np.median(per_ms)) if per_ms else float("nan"),
    }


def compare(world: str, tracker: str, steps: int, seed: int = 0) -> dict[str, float]:
    """One episode of ``tracker`` on ``world`` with each detector: the numbers of the
    ``--episodes`` table."""
    base = load_world(world)
    out: dict[str, float] = {}
    for detector in ("oracle", "cluster"):
        w = dataclasses.replace(base, sensor=dataclasses.replace(base.sensor, detector=detector))
        result = run_episode(w, tracker, steps=steps, seed=seed)
        out[f"visible_{detector}"] = 100.0 * result.metrics["visible_fraction"]
        out[f"perceive_ms_{detector}"] = float(np.median(result.array("perceive_ms")))
        if detector == "cluster":
            for key in ("detection_recall", "detection_precision", "false_track_steps"):
                out[key] = float(result.metrics[key])
            out["wrong_object_s"] = float(result.metrics["wrong_object_s"])
    return out


def print_comparison(worlds: list[str], trackers: list[str], steps: int) -> None:
    """The ``--episodes`` table, one row per world and tracker as it is flown."""
    print(
        "| world | tracker | visible % oracle | visible % cluster | diff (pp) | recall "
        "| precision | false-track steps | wrong object (s) | perceive ms oracle / cluster |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for world in worlds:
        for tracker in trackers:
            m = compare(world, tracker, steps)
            print(
                f"| {world} | {tracker} | {m['visible_oracle']:.1f} | {m['visible_cluster']:.1f} "
                f"| {m['visible_cluster'] - m['visible_oracle']:+.1f} "
                f"| {m['detection_recall']:.3f} | {m['detection_precision']:.3f} "
                f"| {m['false_track_steps']:.0f} | {m['wrong_object_s']:.1f} "
                f"| {m['perceive_ms_oracle']:.1f} / {m['perceive_ms_cluster']:.1f} |",
                flush=True,
            )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("worlds", nargs="+", help="bundled world names or .toml paths")
    parser.add_argument("--steps", type=int, default=150, help="control steps per episode")
    parser.add_argument("--every", type=int, default=3, help="keep every n-th scan")
    parser.add_argument(
        "--episodes",
        nargs="+",
        metavar="TRACKER",
        help="fly these trackers with each detector and print the comparison table",
    )
    args = parser.parse_args()
    if args.episodes:
        print_comparison(args.worlds, args.episodes, args.steps)
        return
    for world in args.worlds:
        m = measure(world, args.steps, args.every)
        print(
            f"{world}: {m['scans']} scans ({m['seen']} with the target in view): "
            f"recall {m['recall']:.3f}, precision {m['precision']:.3f} "
            f"({m['candidates_per_scan']:.2f} candidates/scan); associated {m['associated']}, "
            f"{m['associated_wrong']} not the target; detector {m['detector_ms']:.2f} ms, "
            f"perception {m['perception_ms']:.2f} ms per scan",
            flush=True,
        )


if __name__ == "__main__":
    main()
