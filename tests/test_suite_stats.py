"""Suite statistics from result rows: paired differences, wins/ties/losses and the Wilcoxon p
against hand-computed values, seeded bootstrap CIs, degenerate groups, pooling within
families, and the summary files."""

from __future__ import annotations

import csv
import math
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from aerial_vantage.experiment.reports import write_suite_outputs
from aerial_vantage.experiment.suite_stats import POOLED, mean_ci, summarise_suite, wilcoxon_p
from aerial_vantage.experiment.suite_tables import csv_text, format_table, markdown

STEPS = 100


def row(family: str, tracker: str, seed: int, visible: int, world: str = "w", **extra: Any):
    """One ok episode of ``STEPS`` steps with ``visible`` visible steps (old-style row: no
    optional metrics unless given)."""
    return {
        "family": family,
        "world": world,
        "tracker": tracker,
        "seed": seed,
        "status": "ok",
        "steps": STEPS,
        "visible_steps": visible,
        "visible_fraction": visible / STEPS,
        "collisions": 0,
        "step_ms_median": 2.0,
        **extra,
    }


def paired_rows(family: str, ref: list[int], other: list[int], seed0: int = 0) -> list[dict]:
    return [row(family, "servo", seed0 + k, v) for k, v in enumerate(ref)] + [
        row(family, "vantage", seed0 + k, v) for k, v in enumerate(other)
    ]


@pytest.fixture
def no_warnings():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        yield


def test_paired_statistics_match_a_hand_computed_example(no_warnings):
    # Visible steps of 100: the differences are +1, +2, +3, +4, +5 pp, mean 3.0.
    rows = paired_rows("corner", [50, 60, 70, 80, 90], [51, 62, 73, 84, 95])
    s = summarise_suite(rows, {"corner": "servo"}, n_resamples=999)
    g = s.get("corner", "vantage")
    assert g.n_ok == 5 and g.n_failed == 0
    assert g.visible_pct.mean == pytest.approx((51 + 62 + 73 + 84 + 95) / 5)
    pr = g.paired
    assert pr.reference == "servo" and pr.diff_pp.n == 5
    assert pr.diff_pp.mean == pytest.approx(3.0)
    assert (pr.wins, pr.ties, pr.losses) == (5, 0, 0)
    # Exact null: each of the 2^5 sign patterns equally likely; W+ = 15 only for all signs
    # positive, so the two-sided p is 2 * 1/32.
    assert pr.p == pytest.approx(2 / 32)
    assert pr.diff_pp.lo < 3.0 < pr.diff_pp.hi
    assert 1.0 <= pr.diff_pp.lo and pr.diff_pp.hi <= 5.0
    assert s.get("corner", "servo").paired is None  # the reference itself


def test_wilcoxon_sign_of_the_ranks_and_ties():
    # d = +1 +2 +3 +4 -5: W- = 5; subsets of {1..5} with sum <= 5 are {}, 1, 2, 3, 4, 5,
    # 12, 13, 14, 23 -> 10 of 32, so p = 2 * 10/32.
    assert wilcoxon_p([1.0, 2.0, 3.0, 4.0, -5.0]) == pytest.approx(20 / 32)
    assert wilcoxon_p([0.0, 0.0, 0.0]) == 1.0
    # zsplit keeps ties in the ranking: 15 tied episodes weaken the evidence of 4 that differ.
    assert wilcoxon_p([0.0] * 15 + [5.0, 3.0, 2.0, 4.0]) > wilcoxon_p([5.0, 3.0, 2.0, 4.0])
    rows = paired_rows("f", [50, 60, 70, 80, 90], [52, 60, 69, 83, 94])
    pr = summarise_suite(rows, {"f": "servo"}, n_resamples=999).get("f", "vantage").paired
    assert (pr.wins, pr.ties, pr.losses) == (3, 1, 1)
    assert pr.diff_pp.mean == pytest.approx((2 + 0 - 1 + 3 + 4) / 5)


def test_bootstrap_ci_is_seeded_and_independent_of_other_groups():
    rows = paired_rows("f", [50, 60, 70, 80, 90], [51, 62, 73, 84, 99])
    ref = {"f": "servo", "g": "servo"}
    a = summarise_suite(rows, ref, seed=3).get("f", "vantage")
    b = summarise_suite(rows, ref, seed=3).get("f", "vantage")
    c = summarise_suite(rows, ref, seed=4).get("f", "vantage")
    assert a == b
    assert (c.visible_pct.lo, c.visible_pct.hi) != (a.visible_pct.lo, a.visible_pct.hi)
    assert a.visible_pct.lo < a.visible_pct.mean < a.visible_pct.hi
    more = paired_rows("g", [10, 20], [30, 40]) + rows
    assert summarise_suite(more, ref, seed=3).get("f", "vantage") == a


def test_one_episode_and_all_equal_give_point_intervals(no_warnings):
    one = summarise_suite(paired_rows("f", [40], [70]), {"f": "servo"}).get("f", "vantage")
    assert (one.visible_pct.lo, one.visible_pct.hi) == (70.0, 70.0)
    assert (one.paired.diff_pp.mean, one.paired.diff_pp.lo, one.paired.diff_pp.hi) == (30, 30, 30)
    assert one.paired.p == 1.0
    same = paired_rows("f", [100] * 6, [100] * 6)
    g = summarise_suite(same, {"f": "servo"}).get("f", "vantage")
    assert (g.visible_pct.mean, g.visible_pct.lo, g.visible_pct.hi) == (100.0, 100.0, 100.0)
    assert (g.paired.diff_pp.lo, g.paired.diff_pp.hi, g.paired.p) == (0.0, 0.0, 1.0)
    assert (g.paired.wins, g.paired.ties, g.paired.losses) == (0, 6, 0)
    # Equal up to float rounding (100 * 0.07 = 7.000000000000001) is equal too.
    near = mean_ci([7.0, 100 * 0.07, 7.0], np.random.default_rng(0), 0.95, 999)
    assert near.lo == near.hi == near.mean
    # +1.0000000000000009 and -1 are a tie of |d| (ranks 1.5 each), not ranks 2 and 1.
    noisy = [100 * 0.07 - 6.0, -1.0, 2.0, 3.0, 4.0]
    assert wilcoxon_p(noisy) == wilcoxon_p([1.0, -1.0, 2.0, 3.0, 4.0])
    # Nothing ever lost: no loss reasons, no reacquisition time, but no crash either.
    assert math.isnan(g.reacquire_median_s) and g.recovered_losses == 0


def test_failed_rows_are_counted_and_left_out_of_the_pairs(no_warnings):
    rows = paired_rows("f", [50, 60, 70], [55, 65, 75])
    rows[1] = {**rows[1], "status": "error", "visible_fraction": None, "visible_steps": None}
    s = summarise_suite(rows, {"f": "servo"}, n_resamples=999)
    assert s.n_failed == 1
    assert (s.get("f", "servo").n_ok, s.get("f", "servo").n_failed) == (2, 1)
    v = s.get("f", "vantage")
    assert v.n_ok == 3 and v.paired.diff_pp.n == 2
    assert v.paired.diff_pp.mean == pytest.approx(5.0)
    assert s.get(POOLED, "servo").n_failed == 1


def test_a_later_row_replaces_an_earlier_one_of_the_same_episode():
    rows = paired_rows("f", [50, 60], [55, 65])
    rerun = {**rows[0], "status": "error"}
    s = summarise_suite([rerun] + rows, {"f": "servo"}, n_resamples=999)
    assert s.n_failed == 0 and s.get("f", "servo").n_ok == 2
    assert "Failed episodes" not in markdown(s, [rerun] + rows, title="t")


def test_loss_reasons_reacquisition_collisions_and_near_misses():
    rows = [
        row("f", "servo", 0, 80, lost_blocked_steps=10, lost_range_steps=6, lost_fov_steps=4,
            reacquire_s=[1.0, 3.0], unrecovered_losses=0, collisions=2, near_misses=1,
            exposed_steps=10, min_separation=2.5, step_ms_median=1.0),
        row("f", "servo", 1, 90, lost_blocked_steps=10, lost_range_steps=0, lost_fov_steps=0,
            reacquire_s=[2.0], unrecovered_losses=1, near_misses=3, exposed_steps=20,
            min_separation=1.5, step_ms_median=3.0),
        row("f", "servo", 2, 70, step_ms_median=5.0),  # an old row: no loss metrics
    ]  # fmt: skip
    g = summarise_suite(rows, {}).get("f", "servo")
    # Not-visible steps of the rows that report reasons: 20 + 10 = 30.
    assert g.lost_blocked_pct == pytest.approx(100 * 20 / 30)
    assert g.lost_range_pct == pytest.approx(100 * 6 / 30)
    assert g.lost_fov_pct == pytest.approx(100 * 4 / 30)
    assert (g.reacquire_median_s, g.recovered_losses, g.unrecovered_losses) == (2.0, 3, 1)
    assert (g.collisions, g.collision_episodes, g.near_misses) == (2, 1, 4)
    assert (g.exposed_steps_mean, g.min_separation, g.step_ms_median) == (15.0, 1.5, 3.0)


def test_detection_metrics_are_averaged_over_the_episodes_that_report_them():
    nan = float("nan")
    rows = [
        row("f", "servo", 0, 80, detection_recall=0.9, detection_precision=1.0,
            false_track_steps=0),
        row("f", "servo", 1, 90, detection_recall=0.7, detection_precision=nan,
            false_track_steps=3),
        row("f", "servo", 2, 70),  # an old row: no detection metrics
    ]  # fmt: skip
    s = summarise_suite(rows, {})
    g = s.get("f", "servo")
    assert g.detection_recall_mean == pytest.approx(0.8)
    assert (g.detection_precision_mean, g.false_track_steps) == (1.0, 3)
    assert "0.800 / 1.000" in markdown(s, rows, title="t")
    assert "detection_recall_mean" in csv_text(s).splitlines()[0]
    assert math.isnan(summarise_suite([rows[2]], {}).get("f", "servo").detection_recall_mean)


def test_the_detector_s_misses_are_summed_and_shown_as_shares_of_the_missed_steps():
    misses = ("missed_few_returns_steps", "missed_no_candidate_steps", "missed_not_taken_steps")
    rows = [
        row("f", "servo", 0, 80, **dict(zip(misses, (1, 4, 5), strict=True))),
        row("f", "servo", 1, 90, **dict(zip(misses, (0, 6, 4), strict=True))),
        row("f", "servo", 2, 70),  # an old row: no miss counts
        row("g", "servo", 0, 80, **dict.fromkeys(misses, 0)),  # the oracle: no miss
    ]
    s = summarise_suite(rows, {})
    g = s.get("f", "servo")
    counts = (g.missed_few_returns_steps, g.missed_no_candidate_steps, g.missed_not_taken_steps)
    assert counts == (1, 10, 9)
    lines = markdown(s, rows, title="t").splitlines()
    column = (
        next(line for line in lines if "missed: few returns" in line)
        .split("|")
        .index(" missed: few returns / no candidate / not taken % ")
    )

    def cell(family: str) -> str:
        at = lines.index(f"## {family}")
        row_line = next(x for x in lines[at:] if x.startswith("| servo"))
        return row_line.split("|")[column].strip()

    assert cell("f") == "5 / 50 / 45"  # of the 20 missed steps
    assert cell("g") == "-"  # no miss: no shares
    assert s.get("g", "servo").missed_not_taken_steps == 0
    assert "missed_not_taken_steps" in csv_text(s).splitlines()[0]


def test_missing_optional_metrics_and_a_family_without_reference(tmp_path: Path, no_warnings):
    rows = paired_rows("ref", [50, 60], [70, 80]) + paired_rows("free", [10, 20], [30, 40])
    rows = [{**r, "near_misses": None} if r["seed"] == 0 else r for r in rows]
    s = summarise_suite(rows, {"ref": "servo"}, n_resamples=999)
    free = s.get("free", "vantage")
    assert free.paired is None and s.get("free", "servo").paired is None
    assert free.near_misses is None and free.unrecovered_losses is None
    assert math.isnan(free.lost_blocked_pct) and math.isnan(free.exposed_steps_mean)
    # Pooled: visible % over both families, pairs from the family with a reference only.
    pooled = s.get(POOLED, "vantage")
    assert pooled.visible_pct.mean == pytest.approx((70 + 80 + 30 + 40) / 4)
    assert pooled.paired.diff_pp.n == 2 and pooled.paired.diff_pp.mean == pytest.approx(20.0)
    text = write_suite_outputs(s, rows, tmp_path, title="t", plots=False)
    assert "## free" in text and "## ref (reference: servo)" in text
    assert not list(tmp_path.glob("*.png"))


def test_pooled_row_pairs_within_families_then_pools_the_differences():
    # Same world name and seeds in both families, but different references: pairing across
    # families (vantage of "a" against servo2d of "b") would change every difference.
    a = paired_rows("a", [50, 60, 70], [51, 62, 73])  # +1 +2 +3 against servo
    b = [row("b", "servo2d", k, v) for k, v in enumerate([10, 20])]
    b += [row("b", "vantage", k, v) for k, v in enumerate([14, 25])]  # +4 +5 against servo2d
    s = summarise_suite(a + b, {"a": "servo", "b": "servo2d"}, n_resamples=999)
    pr = s.get(POOLED, "vantage").paired
    assert pr.diff_pp.n == 5 and pr.diff_pp.mean == pytest.approx(3.0)
    assert (pr.wins, pr.ties, pr.losses) == (5, 0, 0)
    assert pr.p == pytest.approx(2 / 32)
    assert pr.reference == "servo / servo2d"
    assert sorted(pr.tracker_pct) == pytest.approx([14, 25, 51, 62, 73])
    assert s.get(POOLED, "servo").paired is None  # reference wherever it runs
    assert [g.family for g in s.groups][-3:] == [POOLED] * 3


def test_writers_produce_the_files_and_every_family(tmp_path: Path):
    rows = paired_rows("corner", [50, 60, 70, 80, 90], [51, 62, 73, 84, 95])
    rows += paired_rows("canyon", [90, 95, 100], [100, 100, 100])
    rows.append({**row("canyon", "sde", 0, 0), "status": "error", "error": "boom"})
    s = summarise_suite(rows, {"corner": "servo", "canyon": "servo"}, n_resamples=999)
    text = write_suite_outputs(s, rows, tmp_path, title="Suite quick", command="aerial-vantage x")
    assert (tmp_path / "summary.md").read_text(encoding="utf-8") == text
    for heading in ("## corner (reference: servo)", "## canyon (reference: servo)", "## Pooled"):
        assert heading in text
    assert "aerial-vantage x" in text and "canyon / w / sde / seed 0: boom" in text
    assert "73.0 [" in text and "| +3.0 [+" in text and "| 5/0/0 | 0.062 |" in text
    for name in ("paired_corner.png", "paired_canyon.png", "paired_differences.png"):
        assert (tmp_path / name).stat().st_size > 1000
        assert f"]({name})" in text
    with (tmp_path / "summary.csv").open(newline="") as fh:
        table = list(csv.DictReader(fh))
    assert [(r["family"], r["tracker"]) for r in table] == [(g.family, g.tracker) for g in s.groups]
    corner = next(r for r in table if (r["family"], r["tracker"]) == ("corner", "vantage"))
    assert float(corner["diff_pp_mean"]) == pytest.approx(3.0)
    assert (corner["wins"], corner["ties"], corner["losses"], corner["n_pairs"]) == (
        "5", "0", "0", "5",
    )  # fmt: skip
    assert float(corner["wilcoxon_p"]) == pytest.approx(0.0625)
    sde = next(r for r in table if r["tracker"] == "sde")
    assert (sde["n_ok"], sde["n_failed"], sde["visible_pct_mean"]) == ("0", "1", "")
    terminal = format_table(s)
    assert "corner" in terminal and "canyon" in terminal and "5/0/0" in terminal


def test_locks_over_a_second_are_counted_with_the_longest_on_any_object_and_on_a_mover():
    rows = [
        row("f", "servo", 0, 80, longest_lock_s=1.0, longest_mover_lock_s=0.0),  # not over
        row("f", "servo", 1, 90, longest_lock_s=2.4, longest_mover_lock_s=2.4),
        row("f", "servo", 2, 70, longest_lock_s=1.1, longest_mover_lock_s=0.5),
        row("f", "servo", 3, 70),  # an old row: no lock metrics
    ]  # fmt: skip
    s = summarise_suite(rows, {})
    g = s.get("f", "servo")
    assert (g.locks, g.mover_locks) == (2, 1)
    assert (g.longest_lock_s, g.longest_mover_lock_s) == (2.4, 2.4)
    assert "2 (2.4) / 1 (2.4)" in markdown(s, rows, title="t")
    header = csv_text(s).splitlines()[0].split(",")
    assert {"locks", "longest_lock_s", "mover_locks", "longest_mover_lock_s"} <= set(header)
    old = summarise_suite([rows[3]], {}).get("f", "servo")
    assert old.locks is None and math.isnan(old.longest_lock_s)
    assert " - |" in markdown(summarise_suite([rows[3]], {}), [rows[3]], title="t")
