"""Measure the target estimators (centroid, Kalman, IMM) against ground truth on suite episodes.

Episodes of a suite's families (``suites/quick.toml`` by default) are flown by one tracker
(servo by default) with the episode's own perception. Every scan that perception saw is fed
again to the three target estimators, built from the episode's ``PerceptionConfig``:

- ``centroid``: :class:`~aerial_vantage.perception.target.TargetTracker`, the hits' centroid
  and the quadratic-fit velocity of thesis sec. 3.1.2 (the default);
- ``kalman``: :class:`~aerial_vantage.perception.target_filter.KalmanTargetFilter`, the
  constant-velocity Kalman filter on the bias-corrected centroid;
- ``imm``: :class:`~aerial_vantage.perception.target_imm.ImmTargetFilter`, the interacting
  multiple model filter of a quiet and a manoeuvring constant-velocity model on the same
  measurement.

Each estimate is scored against the target's true position and velocity at the scan's time
(ground truth, read here and never by perception or a tracker):

- ``pos``: position error (m) on the steps the target was detected;
- ``vel``: velocity error (m/s) on the detected steps where every estimator has a velocity
  estimate (finite sigma: the centroid's from the second detection of a track on);
- ``held``: position error (m) on the steps missed but still tracked (the centroid freezes
  there, the filter predicts);
- ``steady`` (a line below the table): the velocity errors of the steps in straight flight,
  where the target's true acceleration stayed at most 2 m/s^2 over the last 0.5 s, apart
  from those in a manoeuvre (a corner, the random walk's turns), where every estimator lags;
- ``vel/sigma``: median velocity error over its claimed standard deviation (``sqrt(3)
  velocity_sigma``, the three axes): about 0.9 for a calibrated estimate (the median of a
  chi distribution with 3 degrees of freedom over sqrt(3)), far below it for an
  over-cautious one;
- ``los bias``: median signed position error along the true line of sight (m; negative is
  towards the sensor, the centroid's near-side bias).

Two references (a line below the table) put the velocity errors in scale, on the same steps
(but a track's first two): an estimator that knew the target's true velocity exactly, one
scan late (``late``: what no estimate from the scans can beat when the target's next change
cannot be foreseen, as in the random walk's turns), and the same extrapolated by its last
true acceleration (``late + accel``: a steady turn foreseen). Ground truth, for scale only.

The filter's noise model is checked on its own (``consistency`` lines):

- the measurement z (the bias-corrected centroid, :func:`corrected_centroid`) against the
  true position at its time t_z (the mean cast time of the hits; the truth moved there at
  the true velocity), split along the line of sight u and across it: the RMS errors (m) and
  the mean of each squared error over its variance in R (:func:`measurement_noise`; 1 when R
  is calibrated: ``e_u^2 / R_uu`` along, ``|e_perp|^2 / tr((I - uu^T) R)`` across);
- the normalised innovation squared ``y^T S^-1 y`` of each filter's updates
  (``KalmanTargetFilter.innovation``; no ground truth): mean 3 and median 2.37 (chi-square,
  3 degrees of freedom) when the filter is consistent.

``--dump FILE.npz`` saves the measurement errors (e_u, |e_perp|, e_v along the true
velocity, the number of hits n, the distance r, the ray grid step delta) and the normalised
innovations, to fit the noise model.

With ``--closed-loop`` every episode is flown again with ``[perception] target_filter =
"kalman"`` and ``"imm"`` driving the tracker, and the visible fractions and times lost are
compared, episode by episode (``--kalman`` applies to both filters).

    python scripts/measure_estimator.py [--suite quick] [--families corner_hug random_walk]
        [--episodes 2] [--steps 40] [--tracker servo] [--closed-loop]
        [--kalman target_accel_sigma=4 ...] [--param sigma=0.9 ...] [--dump FILE.npz]
        [--by-family]
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import time
from typing import Any

import numpy as np
from numpy.typing import NDArray

from aerial_vantage.experiment import run_episode
from aerial_vantage.experiment.parameters import parse_value
from aerial_vantage.experiment.suite import family_trackers
from aerial_vantage.experiment.suite_draw import draw_world
from aerial_vantage.experiment.suite_parse import load_suite
from aerial_vantage.perception.target import TargetTracker
from aerial_vantage.perception.target_filter import (
    KalmanTargetFilter,
    _pixel,
    corrected_centroid,
    measurement_noise,
    target_hits,
)
from aerial_vantage.perception.target_imm import ImmTargetFilter

ESTIMATORS = ("centroid", "kalman", "imm")
"""The estimators compared, in table order."""

STEADY_ACCEL = 2.0
"""The ``steady`` velocity errors are those of the steps after STEADY_WINDOW seconds in which
the target's true acceleration stayed at most this (m/s^2): straight flight, no corner or
turn of the random walk in the window."""
STEADY_WINDOW = 0.5
"""(s)"""
REFERENCES = ("late", "late + accel")
"""The references of the module docstring: the true velocity one scan late, and the same
extrapolated by its last true acceleration."""


class _Errors:
    """Feeds each perceived scan to every estimator and keeps their errors."""

    def __init__(self, kalman: dict[str, Any] | None = None) -> None:
        self.kalman = dict(kalman or {})
        self.errors: dict[str, dict[str, list[float]]] = {
            e: {"pos": [], "vel": [], "held": [], "los": [], "z": [], "steady": []}
            for e in ESTIMATORS
        }
        self.vel_family: dict[str, list[str]] = {e: [] for e in ESTIMATORS}
        """The family of each entry of ``errors[e]["vel"]``."""
        self.reference: dict[str, list[float]] = {r: [] for r in REFERENCES}
        """The velocity errors of the references of the module docstring."""
        self.reference_family: list[str] = []
        """The family of each entry of ``reference[r]``."""
        # the measurement errors of the filter's z and its normalised innovations
        self.measured: dict[str, list[float]] = {
            k: []
            for k in (
                "e_u",
                "e_perp",
                "e_v",
                "n",
                "r",
                "delta",
                "q_u",
                "q_perp",
                "nis_kalman",
                "nis_imm",
            )
        }

    family = ""
    """The family of the episode being flown (set by :func:`measure`)."""

    def start(self, world, info: dict[str, Any]) -> None:
        # the target's true velocities and times over the last STEADY_WINDOW seconds
        self.history: list[tuple[float, NDArray[np.float64]]] = []
        self.truth: list[tuple[float, NDArray[np.float64]]] = []  # the last two scans'
        config = info["perception"]
        self.kalman_config = dataclasses.replace(config, **self.kalman)
        self.estimators = {
            "centroid": TargetTracker(config),
            "kalman": KalmanTargetFilter(self.kalman_config),
            "imm": ImmTargetFilter(self.kalman_config),
        }

    def _measurement(self, record, scan) -> None:
        """The error of the filter's measurement z against the truth at its time."""
        points, origins, times = target_hits(scan)
        if not len(points):
            return
        config = self.kalman_config
        t_z = min(float(times.mean()), float(record.time))
        x_true = np.asarray(record.target_pos) + np.asarray(record.target_vel) * (
            t_z - float(record.time)
        )
        z, u = corrected_centroid(
            points, origins, config.target_depth_fraction * config.target_radius
        )
        r = float(np.linalg.norm(points.mean(axis=0) - origins.mean(axis=0)))
        delta = _pixel(scan)
        R = measurement_noise(u, len(points), r, delta, config)
        e = z - x_true
        e_u = float(e @ u)
        e_perp = e - e_u * u
        m = self.measured
        m["e_u"].append(e_u)
        m["e_perp"].append(float(np.linalg.norm(e_perp)))
        v_true = np.asarray(record.target_vel)
        m["e_v"].append(float(e @ v_true) / max(float(np.linalg.norm(v_true)), 1e-9))
        m["n"].append(len(points))
        m["r"].append(r)
        m["delta"].append(delta)
        m["q_u"].append(e_u * e_u / float(u @ R @ u))
        m["q_perp"].append(float(e_perp @ e_perp) / float(np.trace(R) - u @ R @ u))

    def step(self, record, scan, scene, output) -> None:
        x_true, v_true = np.asarray(record.target_pos), np.asarray(record.target_vel)
        u = x_true - np.asarray(record.tracker_pos)
        u /= max(float(np.linalg.norm(u)), 1e-9)
        estimates = {n: e.update(scan, record.time) for n, e in self.estimators.items()}
        self._measurement(record, scan)
        for name in ESTIMATORS[1:]:
            innovation = self.estimators[name].innovation
            if innovation is not None:
                y, S = innovation
                self.measured[f"nis_{name}"].append(float(y @ np.linalg.solve(S, y)))
        # Velocities are compared where every estimator has one (the centroid's needs two
        # detections).
        both = all(np.isfinite(e.velocity_sigma) for e in estimates.values())
        steady = self._steady(float(record.time), v_true)
        if both and estimates[ESTIMATORS[0]].detected and len(self.truth) == 2:
            (t0, v0), (t1, v1) = self.truth
            accel = (v1 - v0) / max(t1 - t0, 1e-9)
            late = {"late": v1, "late + accel": v1 + accel * (float(record.time) - t1)}
            for name, v in late.items():
                self.reference[name].append(float(np.linalg.norm(v - v_true)))
            self.reference_family.append(self.family)
        self.truth = [*self.truth[-1:], (float(record.time), v_true.copy())]
        for name, est in estimates.items():
            err = self.errors[name]
            if est.detected:
                err["pos"].append(float(np.linalg.norm(est.position - x_true)))
                err["los"].append(float((est.position - x_true) @ u))
                if both:
                    e_v = float(np.linalg.norm(est.velocity - v_true))
                    err["vel"].append(e_v)
                    self.vel_family[name].append(self.family)
                    err["z"].append(e_v / (math.sqrt(3.0) * est.velocity_sigma))
                    if steady:
                        err["steady"].append(e_v)
            elif est.tracked:
                err["held"].append(float(np.linalg.norm(est.position - x_true)))

    def _steady(self, time: float, v_true: NDArray[np.float64]) -> bool:
        """Whether the target's true acceleration stayed at most STEADY_ACCEL over the last
        STEADY_WINDOW seconds (velocity differences between consecutive steps)."""
        self.history = [(t, v) for t, v in self.history if time - t <= STEADY_WINDOW]
        self.history.append((time, v_true.copy()))
        if len(self.history) < 2:
            return False
        return all(
            float(np.linalg.norm(v1 - v0)) <= STEADY_ACCEL * max(t1 - t0, 1e-9)
            for (t0, v0), (t1, v1) in zip(self.history, self.history[1:], strict=False)
        )

    def finish(self, result) -> None:
        pass


def episodes(suite_name: str, families: list[str] | None, n: int, tracker: str):
    """(world, seed, tracker, family) of the first ``n`` episodes of each chosen family."""
    suite = load_suite(suite_name)
    chosen = [suite.family(f) for f in families] if families else list(suite.families)
    for family in chosen:
        name = family_trackers(family, [tracker])[0]
        for k in range(min(n, family.episodes)):
            world, seed = draw_world(suite, family, k)
            yield world, seed, name, family.name


def measure(
    suite: str = "quick",
    families: list[str] | None = None,
    n_episodes: int = 2,
    steps: int | None = None,
    tracker: str = "servo",
    closed_loop: bool = False,
    kalman: dict[str, Any] | None = None,
    params: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """The errors of the module docstring, pooled over the episodes, and (``closed_loop``)
    the visible fraction of each episode flown with each estimator driving; ``kalman``
    overrides the filter's PerceptionConfig fields (``{"target_accel_sigma": 4.0}``), ``params``
    the tracker's parameters (every run)."""
    errors = _Errors(kalman)
    visible: dict[str, list[float]] = {e: [] for e in ESTIMATORS}
    lost: dict[str, list[float]] = {e: [] for e in ESTIMATORS}
    count = 0
    for world, seed, name, family in episodes(suite, families, n_episodes, tracker):
        errors.family = family
        errors_run = run_episode(
            world, name, steps=steps, seed=seed, observers=[errors], tracker_params=params
        )
        count += 1
        visible["centroid"].append(errors_run.metrics["visible_fraction"])
        lost["centroid"].append(errors_run.metrics["times_lost"])
        for filter_name in ESTIMATORS[1:] if closed_loop else ():
            filter_world = dataclasses.replace(
                world,
                perception={**world.perception, **(kalman or {}), "target_filter": filter_name},
            )
            run = run_episode(filter_world, name, steps=steps, seed=seed, tracker_params=params)
            visible[filter_name].append(run.metrics["visible_fraction"])
            lost[filter_name].append(run.metrics["times_lost"])
    return {
        "episodes": count,
        "errors": errors.errors,
        "vel_family": errors.vel_family,
        "reference": errors.reference,
        "reference_family": errors.reference_family,
        "measured": errors.measured,
        "visible": visible,
        "lost": lost,
    }


def _stats(values: list[float]) -> str:
    if not values:
        return f"{'-':>6} {'-':>6} {'-':>6}"
    a = np.asarray(values)
    return f"{np.median(a):6.3f} {np.percentile(a, 95):6.3f} {a.max():6.3f}"


def _median_p95(values: list[float] | NDArray[np.float64]) -> str:
    a = np.asarray(values)
    return f"{np.median(a):.3f} / {np.percentile(a, 95):.3f}"


def family_lines(result: dict[str, Any]) -> list[str]:
    """Per family, each estimator's velocity error median / 95th percentile (m/s)."""
    first = result["vel_family"][ESTIMATORS[0]]
    lines = []
    for family in dict.fromkeys(first):
        parts = []
        for name in ESTIMATORS:
            of = np.asarray(result["vel_family"][name]) == family
            v = np.asarray(result["errors"][name]["vel"])[of]
            parts.append(f"{name} {_median_p95(v)}")
        of_ref = np.asarray(result.get("reference_family", [])) == family
        for name in REFERENCES if of_ref.any() else ():
            parts.append(f"{name} {_median_p95(np.asarray(result['reference'][name])[of_ref])}")
        lines.append(
            f"velocity error median / p95, {family} ({int(of.sum())}): " + ", ".join(parts)
        )
    return lines


def table(result: dict[str, Any]) -> list[str]:
    """The result as fixed-width lines: per estimator, the counts and median / 95th pct /
    max of each error."""
    head = (
        f"{'estimator':<9} {'n pos':>6} {'pos median  p95    max':>22}   {'n vel':>6} "
        f"{'vel median  p95    max':>22}   {'n held':>6} {'held median p95    max':>22}   "
        f"{'los bias':>8} {'vel/sigma':>9}"
    )
    lines = [head]
    steady_parts = []
    for name in ESTIMATORS:
        e = result["errors"][name]
        bias = f"{np.median(e['los']):8.3f}" if e["los"] else f"{'-':>8}"
        bias += f" {np.median(e['z']):9.3f}" if e["z"] else f" {'-':>9}"
        lines.append(
            f"{name:<9} {len(e['pos']):6d} {_stats(e['pos']):>22}   {len(e['vel']):6d} "
            f"{_stats(e['vel']):>22}   {len(e['held']):6d} {_stats(e['held']):>22}   {bias}"
        )
        if e["steady"]:
            a = np.asarray(e["steady"])
            steady_parts.append(f"{name} {np.median(a):.3f} / {np.percentile(a, 95):.3f}")
    if steady_parts:
        share = len(result["errors"][ESTIMATORS[0]]["steady"]) / max(
            len(result["errors"][ESTIMATORS[0]]["vel"]), 1
        )
        lines.append(
            f"steady flight (true acceleration <= {STEADY_ACCEL:g} m/s^2 over the last "
            f"{STEADY_WINDOW:g} s, {100 * share:.0f} % of the velocity steps): velocity error "
            "median / 95th percentile " + ", ".join(steady_parts)
        )
    ref = result.get("reference", {})
    if ref and all(ref[name] for name in REFERENCES):
        lines.append(
            "references (ground truth, for scale; the same steps): velocity error median / "
            "95th percentile "
            + ", ".join(f"{name} {_median_p95(ref[name])}" for name in REFERENCES)
        )
    m = {k: np.asarray(v) for k, v in result["measured"].items()}
    if m["e_u"].size:
        lines.append(
            f"consistency: measurement z, {m['e_u'].size} scans: RMS error along the line of "
            f"sight {np.sqrt(np.mean(m['e_u'] ** 2)):.3f} m (median {np.median(m['e_u']):.3f}), "
            f"across {np.sqrt(np.mean(m['e_perp'] ** 2) / 2):.3f} m per axis; "
            f"mean e^2/R along {np.mean(m['q_u']):.3f}, across {np.mean(m['q_perp']):.3f} "
            "(1 if calibrated)"
        )
    for name in ESTIMATORS[1:]:
        nis = m[f"nis_{name}"]
        if nis.size:
            lines.append(
                f"consistency: {name}, {nis.size} updates: normalised innovation squared "
                f"mean {np.mean(nis):.2f} (3 if consistent), median {np.median(nis):.2f} (2.37)"
            )
    v = result["visible"]
    if all(v[name] for name in ESTIMATORS):
        lines.append(
            "closed loop, mean visible fraction: "
            + ", ".join(f"{n} {np.mean(v[n]):.3f}" for n in ESTIMATORS)
            + "; mean times lost: "
            + ", ".join(f"{n} {np.mean(result['lost'][n]):.2f}" for n in ESTIMATORS)
        )
        for name in ESTIMATORS[1:]:
            diff = np.asarray(v[name]) - np.asarray(v["centroid"])
            lines.append(
                f"closed loop, {name} against centroid: better in {int((diff > 0).sum())}, "
                f"worse in {int((diff < 0).sum())} of {diff.size} episodes"
            )
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--suite", default="quick", help="bundled suite name or .toml path")
    parser.add_argument("--families", nargs="+", help="family names (default: all)")
    parser.add_argument("--episodes", type=int, default=2, help="episodes per family")
    parser.add_argument("--steps", type=int, help="control steps (default: the family's)")
    parser.add_argument("--tracker", default="servo", help="the tracker flying the episodes")
    parser.add_argument(
        "--closed-loop", action="store_true", help="also fly each episode with each filter"
    )
    parser.add_argument(
        "--by-family", action="store_true", help="also the velocity errors family by family"
    )
    parser.add_argument(
        "--kalman",
        nargs="+",
        default=[],
        metavar="KEY=VALUE",
        help="the filter's [perception] keys, e.g. target_accel_sigma=4",
    )
    parser.add_argument(
        "--param", nargs="+", default=[], metavar="KEY=VALUE", help="the tracker's parameters"
    )
    parser.add_argument("--dump", metavar="FILE.npz", help="save the measurement errors")
    args = parser.parse_args()
    kalman, params = {}, {}
    for items, out in ((args.kalman, kalman), (args.param, params)):
        for item in items:
            key, _, value = item.partition("=")
            out[key] = parse_value(value)
    t0 = time.process_time()
    result = measure(
        args.suite,
        args.families,
        args.episodes,
        args.steps,
        args.tracker,
        args.closed_loop,
        kalman,
        params,
    )
    print(
        f"suite {args.suite}, tracker {args.tracker}{f' {params}' if params else ''}, "
        f"kalman {kalman or 'defaults'}: "
        f"{result['episodes']} episodes "
        f"({time.process_time() - t0:.0f} s CPU); errors in m and m/s"
    )
    for line in table(result) + (family_lines(result) if args.by_family else []):
        print(line)
    if args.dump:
        np.savez(args.dump, **{k: np.asarray(v) for k, v in result["measured"].items()})


if __name__ == "__main__":
    main()
