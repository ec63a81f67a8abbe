"""Suite statistics: per family x tracker, estimates with confidence intervals and paired tests.

Works from the rows of ``results.csv`` alone (one dict per episode run). Only successful rows
(``status == "ok"``) enter the statistics; the others are counted. When a (family, world,
tracker, seed) appears more than once the last row wins, as on resume.

Per group (and pooled per tracker over all families, :class:`FamilyTrackerStats`): the
mean visible % with a bootstrap CI (:func:`scipy.stats.bootstrap`, BCa; percentile where BCa
is undefined); paired against the family's reference tracker, episodes matched by (world,
seed) *within the family* — the pooled row never pairs across families — the mean
difference d = tracker - reference (percentage points) with its CI, wins / ties / losses
by ``visible_steps`` (tie = equal) and the two-sided Wilcoxon signed-rank p
(:func:`scipy.stats.wilcoxon`); why the target was lost (blocked / range / FoV as % of the
not-visible steps); reacquisition, collisions, near misses, exposure and step time.

``zero_method="zsplit"``: ties (both trackers equally visible — common when both keep the
target all the time) enter the ranking and their ranks are split between the two signs, as
Demšar (2006, JMLR 7) recommends for comparing methods over many problems. Dropping them
(``"wilcox"``) would judge a family where 15 of 19 episodes tie as if only the 4 that differ
had been run; ties here are evidence of no difference, so they stay. All differences zero
gives p = 1.

Every resampling draws from its own generator, derived from ``seed`` and the group's names,
so a group's CI does not change when other groups are added or reordered.
"""

from __future__ import annotations

import math
import warnings
import zlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import stats

POOLED = "pooled"
"""Family name of the per-tracker rows pooled over all families."""

LOCK_SECONDS = 1.0
"""A lock counted in :attr:`FamilyTrackerStats.locks`: the estimate on a wrong object for
longer than this without a break (s; issue 27's bound for a lock on a mover)."""


@dataclass(frozen=True)
class Estimate:
    """A mean with its bootstrap confidence interval ``[lo, hi]`` (NaN for no values)."""

    mean: float
    lo: float
    hi: float
    n: int


@dataclass(frozen=True)
class Paired:
    """A tracker against its family's reference, episode by episode."""

    reference: str
    diff_pp: Estimate
    """Mean of tracker - reference visible % (percentage points); ``n`` = pairs."""
    wins: int
    ties: int
    losses: int
    p: float
    """Two-sided Wilcoxon signed-rank p (zero_method ``"zsplit"``; 1.0 if all d = 0)."""
    tracker_pct: tuple[float, ...]
    reference_pct: tuple[float, ...]
    """Visible % of each pair, in (world, seed) order (for the scatter plots)."""


@dataclass(frozen=True)
class FamilyTrackerStats:
    """One family x tracker (or a tracker pooled over families, ``family == POOLED``)."""

    family: str
    tracker: str
    n_ok: int
    n_failed: int
    visible_pct: Estimate
    paired: Paired | None
    """None for the reference itself and in families without a reference."""
    lost_blocked_pct: float
    lost_range_pct: float
    lost_fov_pct: float
    """Loss reasons, % of the not-visible steps of the episodes that report them."""
    reacquire_median_s: float
    """Median time to reacquire (s) over every recovered loss of the group; NaN if none."""
    recovered_losses: int
    unrecovered_losses: int | None
    """Losses never recovered (censored), summed; None when no episode reports them."""
    collisions: int
    collision_episodes: int
    """Episodes with at least one collision."""
    near_misses: int | None
    exposed_steps_mean: float
    """Mean exposed steps per episode (stealth families); NaN when not reported."""
    min_separation: float
    """Smallest tracker-target separation over the episodes (m)."""
    step_ms_median: float
    """Median of the episodes' median control-step time (ms)."""
    detection_recall_mean: float = math.nan
    detection_precision_mean: float = math.nan
    """Mean over the episodes that report them (``[sensor] detector``; 1.0 with the oracle);
    NaN when none does."""
    false_track_steps: int | None = None
    """Steps whose detection lay on something else, summed; None when not reported."""
    missed_few_returns_steps: int | None = None
    missed_no_candidate_steps: int | None = None
    missed_not_taken_steps: int | None = None
    """The steps the recall missed, by why (the episode metrics of the same names), summed;
    None when not reported."""
    locks: int | None = None
    mover_locks: int | None = None
    """Episodes whose ``longest_lock_s`` (on any wrong object) or ``longest_mover_lock_s`` (on
    a moving obstacle) exceeds :data:`LOCK_SECONDS`; None when not reported."""
    longest_lock_s: float = math.nan
    longest_mover_lock_s: float = math.nan
    """The longest of those locks over the episodes (s); NaN when not reported."""


@dataclass(frozen=True)
class SuiteSummary:
    """Every family x tracker of a suite, then one pooled row per tracker."""

    groups: tuple[FamilyTrackerStats, ...]
    families: tuple[str, ...]
    trackers: tuple[str, ...]
    reference: Mapping[str, str]
    confidence: float
    n_failed: int

    def family(self, name: str) -> tuple[FamilyTrackerStats, ...]:
        """The rows of family ``name`` (``POOLED`` for the pooled rows)."""
        return tuple(g for g in self.groups if g.family == name)

    def get(self, family: str, tracker: str) -> FamilyTrackerStats:
        """The row of ``family`` x ``tracker`` (KeyError if absent)."""
        for g in self.groups:
            if (g.family, g.tracker) == (family, tracker):
                return g
        raise KeyError((family, tracker))


def labelled_rng(seed: int, *labels: str) -> np.random.Generator:
    """The bootstrap's generator for one estimate: the seed and its labels (family, tracker,
    what), so that each estimate's interval is independent of the others and reproducible."""
    return np.random.default_rng([seed, zlib.crc32("\0".join(labels).encode())])


def mean_ci(
    values: Sequence[float], rng: np.random.Generator, confidence: float, n_resamples: int
) -> Estimate:
    """Mean of ``values`` with its bootstrap CI; ``[mean, mean]`` for one value or all equal."""
    x = np.asarray(values, dtype=np.float64)
    if x.size == 0:
        return Estimate(math.nan, math.nan, math.nan, 0)
    mean = float(x.mean())
    # Equal up to rounding (7.0 vs 100 * 0.07): the jackknife of BCa would divide 0 by 0.
    if x.size == 1 or np.ptp(x) <= 1e-9 * max(1.0, abs(mean)):
        return Estimate(mean, mean, mean, int(x.size))
    opts = {"n_resamples": n_resamples, "confidence_level": confidence, "rng": rng}
    with warnings.catch_warnings():
        # BCa is undefined when the jackknife is degenerate; then the percentile CI stands.
        warnings.simplefilter("ignore", stats.DegenerateDataWarning)
        warnings.simplefilter("ignore", RuntimeWarning)
        for method in ("BCa", "percentile"):
            ci = stats.bootstrap((x,), np.mean, method=method, **opts).confidence_interval
            if np.isfinite(ci.low) and np.isfinite(ci.high):
                break
    return Estimate(mean, float(ci.low), float(ci.high), int(x.size))


def wilcoxon_p(diffs: Sequence[float]) -> float:
    """Two-sided Wilcoxon signed-rank p of paired differences (zsplit; see module notes)."""
    # Visible % come from whole steps: rounding off float noise keeps equal |d| tied.
    d = np.round(np.asarray(diffs, dtype=np.float64), 9)
    if d.size == 0:
        return math.nan
    if np.all(d == 0.0):
        return 1.0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return float(stats.wilcoxon(d, zero_method="zsplit").pvalue)


def _values(rows: Sequence[dict[str, Any]], key: str) -> list[float]:
    return [float(r[key]) for r in rows if r.get(key) is not None]


def _finite(rows: Sequence[dict[str, Any]], key: str) -> list[float]:
    return [v for v in _values(rows, key) if math.isfinite(v)]


def _total(rows: Sequence[dict[str, Any]], key: str) -> int | None:
    vals = _values(rows, key)
    return int(sum(vals)) if vals else None


def _count_over(rows: Sequence[dict[str, Any]], key: str, bound: float) -> int | None:
    """Rows whose ``key`` exceeds ``bound`` (a rounding's width aside: ten steps of 0.1 s
    are a second); None when no row reports it."""
    vals = _finite(rows, key)
    return sum(v > bound + 1e-9 for v in vals) if vals else None


def _agg(fn: Any, values: list[float]) -> float:
    return float(fn(values)) if values else math.nan


def _pct(r: Mapping[str, Any]) -> float:
    return 100.0 * float(r["visible_fraction"])


def pair_rows(
    pairs: Sequence[tuple[Mapping[str, Any], Mapping[str, Any]]],
    reference: str,
    rng: np.random.Generator,
    confidence: float = 0.95,
    n_resamples: int = 9999,
) -> Paired:
    """The paired comparison of (tracker row, reference row) pairs of one episode each (rows
    of ``results.csv``, parsed or as text): the mean difference of visible % with its
    bootstrap CI, the wins / ties / losses by visible steps, the Wilcoxon p."""
    d = [_pct(t) - _pct(r) for t, r in pairs]
    sign = [int(np.sign(int(t["visible_steps"]) - int(r["visible_steps"]))) for t, r in pairs]
    return Paired(
        reference=reference,
        diff_pp=mean_ci(d, rng, confidence, n_resamples),
        wins=sign.count(1),
        ties=sign.count(0),
        losses=sign.count(-1),
        p=wilcoxon_p(d),
        tracker_pct=tuple(_pct(t) for t, _ in pairs),
        reference_pct=tuple(_pct(r) for _, r in pairs),
    )


def _group(
    family: str,
    tracker: str,
    ok: list[dict[str, Any]],
    n_failed: int,
    pairs: list[tuple[dict[str, Any], dict[str, Any]]],
    reference: str | None,
    seed: int,
    confidence: float,
    n_resamples: int,
) -> FamilyTrackerStats:
    paired = None
    if reference is not None and pairs:
        rng = labelled_rng(seed, family, tracker, "diff")
        paired = pair_rows(pairs, reference, rng, confidence, n_resamples)
    reasons = ("lost_blocked_steps", "lost_range_steps", "lost_fov_steps")
    told = [r for r in ok if all(r.get(k) is not None for k in reasons)]
    not_visible = sum(int(r["steps"]) - int(r["visible_steps"]) for r in told)
    shares = [
        100.0 * sum(float(r[k]) for r in told) / not_visible if not_visible else math.nan
        for k in reasons
    ]
    reacquire = [float(s) for r in ok for s in (r.get("reacquire_s") or [])]
    collisions = [int(r["collisions"]) for r in ok]
    return FamilyTrackerStats(
        family=family,
        tracker=tracker,
        n_ok=len(ok),
        n_failed=n_failed,
        visible_pct=mean_ci(
            [_pct(r) for r in ok],
            labelled_rng(seed, family, tracker, "visible"),
            confidence,
            n_resamples,
        ),
        paired=paired,
        lost_blocked_pct=shares[0],
        lost_range_pct=shares[1],
        lost_fov_pct=shares[2],
        reacquire_median_s=_agg(np.median, reacquire),
        recovered_losses=len(reacquire),
        unrecovered_losses=_total(ok, "unrecovered_losses"),
        collisions=sum(collisions),
        collision_episodes=sum(1 for c in collisions if c > 0),
        near_misses=_total(ok, "near_misses"),
        exposed_steps_mean=_agg(np.mean, _values(ok, "exposed_steps")),
        min_separation=_agg(np.min, _values(ok, "min_separation")),
        step_ms_median=_agg(np.median, _values(ok, "step_ms_median")),
        detection_recall_mean=_agg(np.mean, _finite(ok, "detection_recall")),
        detection_precision_mean=_agg(np.mean, _finite(ok, "detection_precision")),
        false_track_steps=_total(ok, "false_track_steps"),
        missed_few_returns_steps=_total(ok, "missed_few_returns_steps"),
        missed_no_candidate_steps=_total(ok, "missed_no_candidate_steps"),
        missed_not_taken_steps=_total(ok, "missed_not_taken_steps"),
        locks=_count_over(ok, "longest_lock_s", LOCK_SECONDS),
        mover_locks=_count_over(ok, "longest_mover_lock_s", LOCK_SECONDS),
        longest_lock_s=_agg(np.max, _finite(ok, "longest_lock_s")),
        longest_mover_lock_s=_agg(np.max, _finite(ok, "longest_mover_lock_s")),
    )


def summarise_suite(
    rows: Sequence[dict[str, Any]],
    reference: Mapping[str, str],
    *,
    seed: int = 0,
    confidence: float = 0.95,
    n_resamples: int = 9999,
) -> SuiteSummary:
    """Statistics of a suite's result rows, per family x tracker and pooled per tracker.

    Parameters
    ----------
    rows : list of dict
        One per episode run, as read back from ``results.csv``.
    reference : mapping of str to str
        Family -> its reference tracker; families not in it get no paired statistics.
    seed : int
        Base seed of the bootstrap resampling (deterministic for a fixed seed).
    confidence : float
        Confidence level of every interval.
    n_resamples : int
        Bootstrap resamples per interval.

    Returns
    -------
    SuiteSummary
        Families and trackers in order of first appearance; the pooled rows last.
    """
    runs: dict[tuple[str, str], dict[tuple[str, int], dict[str, Any]]] = {}
    for r in rows:  # (family, tracker) -> (world, seed) -> row; a later row replaces one
        runs.setdefault((str(r["family"]), str(r["tracker"])), {})[
            (str(r["world"]), int(r["seed"]))
        ] = r
    families = list(dict.fromkeys(f for f, _ in runs))
    trackers = list(dict.fromkeys(t for _, t in runs))
    kw: dict[str, Any] = {"seed": seed, "confidence": confidence, "n_resamples": n_resamples}
    groups = []
    pool: dict[str, tuple[list, ...]] = {t: ([], [], [], []) for t in trackers}
    for family in families:
        ref = reference.get(family)
        ref_runs = runs.get((family, ref), {}) if ref is not None else {}
        ref_ok = {k: r for k, r in ref_runs.items() if r["status"] == "ok"}
        for tracker in trackers:
            if (family, tracker) not in runs:
                continue
            found = sorted(runs[(family, tracker)].items())
            good = [r for _, r in found if r["status"] == "ok"]
            failed = [r for _, r in found if r["status"] != "ok"]
            pairs = [] if tracker == ref else [
                (r, ref_ok[k]) for k, r in found if r["status"] == "ok" and k in ref_ok
            ]  # fmt: skip
            by = ref if pairs else None
            groups.append(_group(family, tracker, good, len(failed), pairs, by, **kw))
            news: tuple[list[Any], ...] = (good, failed, pairs, [by])
            for acc, new in zip(pool[tracker], news, strict=True):
                acc += new  # pairs are formed within the family, then pooled
    for t, (good, failed, pairs, refs) in pool.items():
        by = " / ".join(sorted(set(refs) - {None})) or None
        groups.append(_group(POOLED, t, good, len(failed), pairs, by, **kw))
    return SuiteSummary(
        groups=tuple(groups),
        families=tuple(families),
        trackers=tuple(trackers),
        reference=dict(reference),
        confidence=confidence,
        n_failed=sum(len(failed) for _, failed, _, _ in pool.values()),
    )


# --------------------------------------------------------------------------------------
# Formatting and files
# --------------------------------------------------------------------------------------
