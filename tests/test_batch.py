"""Headless batches: seeds, the results file, resume after a kill, failure isolation, the
same results for any number of workers, summaries and argument errors."""

from __future__ import annotations

import csv
import math
import os
import signal
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import pytest

from aerial_vantage.cli import main
from aerial_vantage.cli.batch import parse_seeds
from aerial_vantage.errors import UserError
from aerial_vantage.experiment.batch import WORKER_DIED, plan_batch, run_batch
from aerial_vantage.experiment.executors import LocalExecutor, make_executor
from aerial_vantage.experiment.jobs import (
    STATUS_ERROR,
    STATUS_OK,
    is_timing_column,
    result_columns,
    run_job,
)
from aerial_vantage.experiment.results_file import ResultsFile, parse_cell
from aerial_vantage.experiment.summary import format_table, markdown, spread, summarise
from aerial_vantage.recording.readback import read_recording

NOISY_WORLD = """\
name = "noisy_street"
description = "A random-walk target and a noisy laser between two buildings (seeds matter)."
dt = 0.1
steps = 40

[[buildings]]
center = [0.0, 0.0]
size = [14.0, 14.0, 12.0]

[[buildings]]
center = [27.0, 0.0]
size = [16.0, 16.0, 35.0]

[tracker]
start = [-14.0, -11.0, 10.5]
max_speed = 3.0

[target]
start = [-4.0, -11.0, 10.5]
max_speed = 2.0
motion = "random"

[sensor]
noise_sigma = 0.02
dropout = 0.01
"""

BOOM_TRACKER = '''\
"""A test-only tracker that hovers, then raises in its third control step."""
import numpy as np
from aerial_vantage.tracking.base import TrackerOutput


class BoomTracker:
    name = "boom"
    planar = False

    def __init__(self):
        self.k = 0

    @classmethod
    def from_params(cls, context, params):
        return cls()

    def reset(self):
        self.k = 0

    def act(self, scene, dt):
        self.k += 1
        if self.k == 3:
            raise RuntimeError("boom at step 3")
        return TrackerOutput(np.zeros(3))
'''


def cli(*args: str, env_extra: dict | None = None, **kwargs) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONHASHSEED": "0", **(env_extra or {})}
    return subprocess.run(
        [sys.executable, "-m", "aerial_vantage", *args],
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
        **kwargs,
    )


def cli_with_boom(tmp_path: Path, *args: str) -> subprocess.CompletedProcess:
    """``aerial-vantage batch ARGS`` with :data:`BOOM_TRACKER` registered as ``boom``."""
    (tmp_path / "boom_tracker.py").write_text(BOOM_TRACKER)
    return cli(
        "batch",
        "--tracker-class",
        "boom=boom_tracker:BoomTracker",
        *args,
        env_extra={"PYTHONPATH": str(tmp_path)},
    )


def read_rows(path: Path) -> list[dict]:
    with path.open(newline="") as fh:
        return list(csv.DictReader(fh))


def comparable(row: dict) -> dict:
    """A row without what measures the machine (wall times, worker names)."""
    return {k: v for k, v in row.items() if not is_timing_column(k)}


@pytest.fixture
def noisy_world(tmp_path: Path) -> Path:
    path = tmp_path / "noisy_street.toml"
    path.write_text(NOISY_WORLD)
    return path


# ------------------------------------------------------------------------------ units


@pytest.mark.parametrize(
    ("text", "seeds"),
    [
        ("0:20", list(range(20))),
        ("3:5", [3, 4]),
        ("7", [7]),
        ("1,4,9", [1, 4, 9]),
        (" 2:3 ", [2]),
    ],
)
def test_parse_seeds(text: str, seeds: list[int]) -> None:
    assert parse_seeds(text) == seeds


@pytest.mark.parametrize("text", ["5:2", "3:3", "-1:3", "a:b", "1,1", "", "1:2:3", "-4"])
def test_parse_seeds_rejects(text: str) -> None:
    with pytest.raises(UserError, match="--seeds"):
        parse_seeds(text)


@pytest.mark.parametrize("value", [None, [], [3, 1, 4], 0, 17, 0.1, 1.0 / 3.0, 1e-300, "ok", "a b"])
def test_cells_round_trip_exactly(value) -> None:
    from aerial_vantage.experiment.results_file import _cell

    assert parse_cell(_cell(value)) == value


def test_timing_columns_are_the_machine_dependent_ones() -> None:
    timing = {c for c in result_columns() if is_timing_column(c)}
    assert timing == {"wall_s", "cpu_s", "host", "step_ms_median"}


def test_results_file_drops_a_cut_line_and_rejects_other_headers(tmp_path: Path) -> None:
    cols = ("world", "tracker", "seed", "status", "x")
    path = tmp_path / "r.csv"
    rf = ResultsFile(path, cols)
    rf.append({"world": "w", "tracker": "t", "seed": 0, "status": "ok", "x": [1, 2]})
    rf.append({"world": "w", "tracker": "t", "seed": 1, "status": "error", "x": None})
    with path.open("a") as fh:
        fh.write("w,t,2,o")  # a crash in the middle of a row
    again = ResultsFile(path, cols)
    assert [r["seed"] for r in again.rows] == [0, 1]
    assert again.rows[0]["x"] == [1, 2] and again.rows[1]["x"] is None
    assert path.read_text().endswith("\n") and path.read_text().count("\n") == 3
    again.append({"world": "w", "tracker": "t", "seed": 2, "status": "ok", "x": 3})
    assert sorted(ResultsFile(path, cols).latest()) == [("w", "t", 0), ("w", "t", 1), ("w", "t", 2)]
    with pytest.raises(UserError, match="another --out"):
        ResultsFile(path, cols + ("y",))


def test_spread_hand_computed() -> None:
    s = spread([1, 2, 3, 4])
    assert (s.mean, s.lo, s.hi, s.n) == (2.5, 1.0, 4.0, 4)
    assert s.std == pytest.approx(math.sqrt(5.0 / 3.0))
    assert spread([5.0]).std == 0.0
    empty = spread([None, float("nan")])
    assert empty.n == 0 and math.isnan(empty.mean) and empty.text() == "-"


def test_summary_counts_errors_and_leaves_them_out() -> None:
    base = {"world": "w", "tracker": "servo", "times_lost": 1, "collisions": 0, "error": ""}
    rows = [
        {**base, "seed": 0, "status": "ok", "visible_fraction": 0.5, "step_ms_median": 10.0},
        {**base, "seed": 1, "status": "ok", "visible_fraction": 1.0, "step_ms_median": 20.0},
        {
            **base,
            "seed": 2,
            "status": "error",
            "error": "RuntimeError: x",
            "visible_fraction": None,
            "step_ms_median": None,
            "times_lost": None,
            "collisions": None,
        },
    ]
    (g,) = summarise(rows)
    assert (g.episodes, g.errors) == (3, 1)
    assert g.visible_pct.mean == 75.0 and g.visible_pct.std == pytest.approx(math.sqrt(2) * 25)
    assert g.step_ms.mean == 15.0 and g.visible_values == (50.0, 100.0)
    table = format_table([g])
    assert "75.0 ± 35.4" in table and "2/3" in table
    md = markdown([g], rows, command="aerial-vantage batch w")
    assert "- w / servo / seed 2: RuntimeError: x" in md and "| w | servo | 2/3 |" in md


def test_plan_is_seed_major_and_checks_names(tmp_path: Path) -> None:
    plan = plan_batch(["two_buildings", "single_wall"], ["servo"], [0, 1], steps=5)
    assert [e.key for e in plan.episodes] == [
        ("two_buildings", "servo", 0),
        ("single_wall", "servo", 0),
        ("two_buildings", "servo", 1),
        ("single_wall", "servo", 1),
    ]
    assert all(e.steps == 5 and len(e.world_hash) == 16 for e in plan.episodes)
    with pytest.raises(UserError, match="two worlds are named 'two_buildings'"):
        plan_batch(["two_buildings", "two_buildings"], ["servo"], [0])


def test_dask_executor_without_the_extra_is_a_clear_error(monkeypatch, tmp_path, capsys) -> None:
    monkeypatch.setitem(sys.modules, "distributed", None)
    with pytest.raises(UserError, match=r"pip install -e '\.\[cluster\]'"):
        make_executor("dask", 1)
    out = tmp_path / "out"
    assert main(["batch", "single_wall", "--executor", "dask", "--out", str(out)]) == 2
    assert "[cluster]" in capsys.readouterr().err and not out.exists()


# ------------------------------------------------------------------------------ arguments


@pytest.mark.parametrize(
    ("args", "fragment"),
    [
        (["two_buildings", "--trackers", "servo,nope"], "unknown tracker 'nope'"),
        (["two_buildings", "--seeds", "5:2"], "--seeds"),
        (["no_such_world"], "no_such_world"),
        ([], "at least one WORLD"),
        (["two_buildings", "--scheduler", "tcp://127.0.0.1:8786"], "--scheduler"),
        (["two_buildings", "--record-detail", "full"], "--record-detail: only used with --record"),
        (
            ["two_buildings", "--tracker-class", "x=no_such_module:X", "--trackers", "x"],
            "cannot import",
        ),
    ],
)
def test_bad_arguments_fail_before_any_work(tmp_path: Path, capsys, args, fragment) -> None:
    out = tmp_path / "out"
    assert main(["batch", *args, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and fragment in err[0] and "Traceback" not in err[0]
    assert not out.exists()


# ------------------------------------------------------------------------------ running


def test_same_results_for_one_and_two_workers_and_in_process(
    noisy_world: Path, tmp_path: Path
) -> None:
    plan = plan_batch([str(noisy_world)], ["servo"], [0, 1, 2], steps=12)
    results = {}
    for jobs in (1, 2):
        executor = LocalExecutor(jobs)
        try:
            report = run_batch(plan, tmp_path / f"jobs{jobs}", executor, progress=False)
        finally:
            executor.close()
        assert (report.ran, report.ok, report.errors) == (3, 3, 0)
        results[jobs] = {
            (r["world"], r["tracker"], r["seed"]): comparable(r)
            for r in read_rows(tmp_path / f"jobs{jobs}" / "results.csv")
        }
    assert results[1] == results[2]
    direct = run_job(plan.episodes[1])
    row = results[1][("noisy_street", "servo", "1")]
    assert float(row["max_tracker_altitude"]) == direct["max_tracker_altitude"]
    assert int(row["visible_steps"]) == direct["visible_steps"]
    # The seeds matter in this world, so equality above is not vacuous.
    altitudes = {r["max_tracker_altitude"] for r in results[1].values()}
    assert len(altitudes) > 1


def test_failing_episodes_are_recorded_and_the_others_go_on(tmp_path: Path) -> None:
    out = tmp_path / "out"
    proc = cli_with_boom(
        tmp_path,
        "two_buildings",
        "--trackers",
        "servo,boom",
        "--seeds",
        "0:2",
        "--steps",
        "6",
        "--jobs",
        "2",
        "--out",
        str(out),
    )
    assert proc.returncode == 1, proc.stderr
    rows = read_rows(out / "results.csv")
    status = {(r["tracker"], r["seed"]): (r["status"], r["error"]) for r in rows}
    assert status == {
        ("servo", "0"): (STATUS_OK, ""),
        ("servo", "1"): (STATUS_OK, ""),
        ("boom", "0"): (STATUS_ERROR, "RuntimeError: boom at step 3"),
        ("boom", "1"): (STATUS_ERROR, "RuntimeError: boom at step 3"),
    }
    assert all(int(r["steps"]) == 6 for r in rows if r["status"] == STATUS_OK)
    trace = (out / "errors" / "two_buildings__boom__0.txt").read_text()
    assert "boom at step 3" in trace and "Traceback" in trace
    assert "servo" in proc.stdout and "0/2" in proc.stdout  # the summary still printed
    assert "2 episode(s) failed" in proc.stderr
    assert "boom / seed 1: RuntimeError: boom at step 3" in (out / "summary.md").read_text()


def test_batch_keeps_the_recordings_of_lost_and_failed_episodes(tmp_path: Path) -> None:
    out = tmp_path / "out"
    proc = cli_with_boom(
        tmp_path,
        "single_wall",
        "two_buildings",
        "--trackers",
        "servo,vantage,boom",
        "--seeds",
        "0",
        "--steps",
        "62",  # servo loses the target behind single_wall at step 60, vantage at 64
        "--jobs",
        "2",
        "--record",
        "lost",
        "--no-plots",
        "--out",
        str(out),
    )
    assert proc.returncode == 1, proc.stderr  # the boom episodes failed
    rows = read_rows(out / "results.csv")
    wanted = {
        f"{r['world']}__{r['tracker']}__{r['seed']}.rrd"
        for r in rows
        if r["status"] == STATUS_ERROR or int(r["visible_steps"]) < int(r["steps"])
    }
    kept = {p.name for p in (out / "recordings").iterdir()}
    assert kept == wanted  # and no partial file is left behind
    lost_ok = [
        r
        for r in rows
        if r["status"] == STATUS_OK and f"{r['world']}__{r['tracker']}__0.rrd" in kept
    ]
    assert lost_ok and len(wanted) < len(rows)  # some kept, some dropped
    for r in lost_ok:
        steps = read_recording(out / "recordings" / f"{r['world']}__{r['tracker']}__0.rrd").steps
        assert steps["/world/tracker"] == list(range(62))
    # A failed episode's recording holds the steps before the error (boom raises in step 2).
    failed = read_recording(out / "recordings" / "single_wall__boom__0.rrd")
    assert failed.steps["/world/tracker"] == [0, 1]
    assert f"{len(wanted)} recording(s) kept in {out / 'recordings'}" in proc.stdout
    summary = (out / "summary.md").read_text()
    assert "## Recordings" in summary
    assert "(recordings/single_wall__boom__0.rrd): single_wall / boom / seed 0, failed:" in summary
    assert all(f"[recordings/{name}]" in summary for name in wanted)


def test_record_all_keeps_every_episode_and_changes_no_result(noisy_world, tmp_path) -> None:
    plan = plan_batch([str(noisy_world)], ["servo"], [0, 1], steps=10)
    recorded = plan_batch([str(noisy_world)], ["servo"], [0, 1], steps=10, record="all")
    executor = LocalExecutor(1)
    try:
        plain = run_batch(plan, tmp_path / "plain", executor, progress=False)
        report = run_batch(recorded, tmp_path / "rec", executor, progress=False)
    finally:
        executor.close()
    assert report.recorded == 2
    for a, b in zip(plain.rows, report.rows, strict=True):
        assert comparable(a) == comparable(b)
    for seed in (0, 1):
        contents = read_recording(
            tmp_path / "rec" / "recordings" / f"noisy_street__servo__{seed}.rrd"
        )
        assert contents.steps["/metrics/visible"] == list(range(10))
    with pytest.raises(UserError, match="--record: expected one of lost, failed, all"):
        plan_batch([str(noisy_world)], ["servo"], [0], record="some")


def test_an_episode_that_kills_its_worker_is_isolated(tmp_path: Path, monkeypatch) -> None:
    (tmp_path / "crash_tracker.py").write_text(
        BOOM_TRACKER.replace('raise RuntimeError("boom at step 3")', "os._exit(3)").replace(
            "import numpy as np", "import os\nimport numpy as np"
        )
    )
    monkeypatch.syspath_prepend(str(tmp_path))  # spawned workers inherit sys.path
    plan = plan_batch(
        ["single_wall"],
        ["servo", "crash"],
        [0],
        steps=5,
        extra_trackers={"crash": "crash_tracker:BoomTracker"},
        record="failed",
    )
    executor = LocalExecutor(1)
    try:
        report = run_batch(plan, tmp_path / "out", executor, progress=False, log=lambda _: None)
    finally:
        executor.close()
    status = {(r["tracker"], r["seed"]): (r["status"], r["error"]) for r in report.rows}
    assert status == {
        ("servo", 0): (STATUS_OK, None),
        ("crash", 0): (STATUS_ERROR, WORKER_DIED),
    }
    assert len(read_rows(tmp_path / "out" / "results.csv")) == 2
    # Nothing readable is left of the dead worker's recording, and no part file.
    assert list((tmp_path / "out" / "recordings").iterdir()) == []


def test_killed_batch_resumes_without_running_any_episode_twice(tmp_path: Path) -> None:
    out = tmp_path / "out"
    args = [
        "batch",
        "two_buildings",
        "single_wall",
        "--trackers",
        "servo",
        "--seeds",
        "0:3",
        "--steps",
        "10",
        "--jobs",
        "1",
        "--out",
        str(out),
        "--no-plots",
    ]
    results = out / "results.csv"
    proc = subprocess.Popen(
        [sys.executable, "-m", "aerial_vantage", *args],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and proc.poll() is None:
            if results.exists() and results.read_text().count("\n") >= 2:
                break
            time.sleep(0.02)
    finally:
        # The whole session: the batch and its worker processes.
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    first = read_rows(results)
    assert 1 <= len(first) < 6, "the batch should have been killed part-way"

    again = cli(*args)
    assert again.returncode == 0, again.stderr
    assert f"{6 - len(first)} episode(s) run" in again.stdout
    assert f"{len(first)} already in" in again.stdout
    rows = read_rows(results)
    keys = Counter((r["world"], r["seed"]) for r in rows)
    assert set(keys) == {(w, str(s)) for w in ("two_buildings", "single_wall") for s in range(3)}
    assert max(keys.values()) == 1
    assert rows[: len(first)] == first  # what was finished before the kill is kept as it was
    assert all(r["status"] == STATUS_OK for r in rows)
