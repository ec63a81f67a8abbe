"""Batches under faults: a hung tracker, a killed or interrupted batch process, two batches
on one directory, a damaged results file, world names that try to leave ``--out``.

Reproduce by hand (``hang_tracker.py`` is :data:`HANG_TRACKER` in a directory on PYTHONPATH)::

    aerial-vantage batch single_wall --tracker-class hang=hang_tracker:HangTracker \\
        --trackers hang,servo --seeds 0:2 --steps 5 --episode-timeout 2 --out /tmp/b
    # then, with a batch of hung episodes running: kill -9 <batch pid>, or kill -INT
    # <batch pid>, and list the workers: pgrep -f multiprocessing.spawn (none within 2 s)
"""

from __future__ import annotations

import dataclasses
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from aerial_vantage.bounds import safe_stem
from aerial_vantage.cli import main
from aerial_vantage.errors import UserError
from aerial_vantage.experiment.batch import plan_batch, run_batch
from aerial_vantage.experiment.executors import PARENT_POLL_S, LocalExecutor
from aerial_vantage.experiment.jobs import STATUS_OK, STATUS_TIMEOUT, result_columns
from aerial_vantage.experiment.results_file import ResultsFile, batch_lock

HANG_TRACKER = '''\
"""A test-only tracker that hovers, then hangs in its second control step."""
import time

import numpy as np

from aerial_vantage.tracking.base import TrackerOutput


class HangTracker:
    name = "hang"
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
        if self.k == 2:
            time.sleep(3600)
        return TrackerOutput(np.zeros(3))
'''

BOOM_TRACKER = HANG_TRACKER.replace("time.sleep(3600)", 'raise RuntimeError("boom")')


def env_with(path: Path) -> dict[str, str]:
    paths = [str(path), os.environ.get("PYTHONPATH", "")]
    return {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in paths if p)}


def children(pid: int) -> list[int]:
    """Live (non-zombie) processes whose parent is ``pid`` (Linux /proc)."""
    out = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            fields = Path(f"/proc/{entry}/stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid and fields[0] != "Z":
            out.append(int(entry))
    return out


def cmdline(pid: int) -> bytes:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes()
    except OSError:  # gone meanwhile
        return b""


def alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def hung_batch(tmp_path: Path) -> tuple[subprocess.Popen, list[int]]:
    """A batch of two hung episodes on two workers, started as a real process; returns it
    and its worker pids once both workers run an episode."""
    (tmp_path / "hang_tracker.py").write_text(HANG_TRACKER)
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "aerial_vantage",
            "batch",
            "single_wall",
            "--tracker-class",
            "hang=hang_tracker:HangTracker",
            "--trackers",
            "hang",
            "--seeds",
            "0:2",
            "--steps",
            "5",
            "--jobs",
            "2",
            "--out",
            str(tmp_path / "out"),
            "--no-plots",
            "--quiet",
        ],
        env=env_with(tmp_path),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        # A Ctrl-C must reach Python even if this test runs with SIGINT ignored.
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    workers: list[int] = []
    deadline = time.monotonic() + 90
    while time.monotonic() < deadline and proc.poll() is None:
        workers = [p for p in children(proc.pid) if b"spawn_main" in cmdline(p)]
        if len(workers) == 2:
            break
        time.sleep(0.1)
    assert len(workers) == 2, "the batch did not start its two workers"
    time.sleep(8.0)  # imports, world build, the first step: the episodes are now hung
    assert proc.poll() is None
    return proc, workers


def test_killing_the_batch_process_leaves_no_orphan_worker(tmp_path: Path) -> None:
    proc, workers = hung_batch(tmp_path)
    proc.kill()
    proc.wait(timeout=10)
    deadline = time.monotonic() + 4 * PARENT_POLL_S + 3
    while time.monotonic() < deadline and any(alive(p) for p in workers):
        time.sleep(0.1)
    assert not any(alive(p) for p in workers), "workers outlived their batch"


def test_ctrl_c_stops_hung_workers_within_seconds(tmp_path: Path) -> None:
    proc, workers = hung_batch(tmp_path)
    t0 = time.monotonic()
    proc.send_signal(signal.SIGINT)
    proc.wait(timeout=10)
    assert time.monotonic() - t0 < 5.0
    assert proc.returncode == 130
    err = proc.stderr.read()
    assert "interrupted" in err and "Traceback" not in err
    time.sleep(0.5)
    assert not any(alive(p) for p in workers)


def test_a_hung_episode_times_out_and_its_worker_is_replaced(tmp_path: Path) -> None:
    (tmp_path / "hang_tracker.py").write_text(HANG_TRACKER)
    t0 = time.monotonic()
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "aerial_vantage",
            "batch",
            "single_wall",
            "--tracker-class",
            "hang=hang_tracker:HangTracker",
            "--trackers",
            "hang,servo",
            "--seeds",
            "0:2",
            "--steps",
            "5",
            "--jobs",
            "1",
            # long enough for a fresh worker's first (5-step) episode on a loaded machine
            "--episode-timeout",
            "10",
            "--out",
            str(tmp_path / "out"),
            "--no-plots",
        ],
        env=env_with(tmp_path),
        capture_output=True,
        text=True,
        timeout=240,
    )
    assert proc.returncode == 1, proc.stderr  # episodes failed (timed out), none hung
    assert "Traceback" not in proc.stderr
    rows = ResultsFile(tmp_path / "out" / "results.csv", result_columns()).latest()
    status = {k[1:]: r["status"] for k, r in rows.items()}
    # One worker: each hang is stopped after 10 s and the servo episodes after it still run
    # on the replacement worker.
    assert status == {
        ("hang", 0): STATUS_TIMEOUT,
        ("servo", 0): STATUS_OK,
        ("hang", 1): STATUS_TIMEOUT,
        ("servo", 1): STATUS_OK,
    }
    assert all("--episode-timeout" in rows[k]["error"] for k in rows if k[1] == "hang")
    assert time.monotonic() - t0 < 200


def test_a_second_batch_on_the_same_directory_refuses(tmp_path: Path, capsys) -> None:
    out = tmp_path / "out"
    out.mkdir()
    # Another process holds the lock (as a running batch does) ...
    holder = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import sys, time\n"
            "from pathlib import Path\n"
            "from aerial_vantage.experiment.results_file import batch_lock\n"
            "with batch_lock(Path(sys.argv[1])):\n"
            "    print('locked', flush=True)\n"
            "    time.sleep(60)\n",
            str(out),
        ],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert holder.stdout.readline().strip() == "locked"
        code = main(["batch", "single_wall", "--seeds", "0", "--steps", "2", "--out", str(out)])
        err = capsys.readouterr().err
        assert code == 2 and len(err.strip().splitlines()) == 1
        assert "another batch" in err and str(holder.pid) in err
        assert not (out / "results.csv").exists()  # refused before touching the results
    finally:
        holder.kill()
        holder.wait()
    # ... and once it is gone (killed: the system releases its lock) the directory is free.
    with batch_lock(out):
        pass


def test_the_lock_is_reentrant_in_one_process(tmp_path: Path) -> None:
    with batch_lock(tmp_path), batch_lock(tmp_path):
        pass


@pytest.fixture(scope="module")
def finished_batch(tmp_path_factory) -> Path:
    """The directory of a finished two-episode batch (copied by each test that damages it)."""
    out = tmp_path_factory.mktemp("finished") / "out"
    plan = plan_batch(["single_wall"], ["servo"], [0, 1], steps=2)
    executor = LocalExecutor(1)
    try:
        run_batch(plan, out, executor, progress=False, log=lambda _: None)
    finally:
        executor.close()
    return out


@pytest.mark.parametrize(
    ("damage", "fragment"),
    [
        (
            lambda p: p.write_bytes(p.read_bytes().replace(b"single_wall", b"single\xffwall", 1)),
            "line 2: not UTF-8",
        ),
        (
            lambda p: p.write_bytes(p.read_bytes().replace(b",servo,0,", b",servo,abc,", 1)),
            "line 2: the row fails its row_check",
        ),
        (lambda p: (p.unlink(), p.mkdir()), "is a directory"),
    ],
    ids=["not-utf8", "seed-abc", "a-directory"],
)
def test_a_damaged_results_file_is_one_line_and_kept(
    damage, fragment, finished_batch, tmp_path, capsys
):
    out = tmp_path / "out"
    shutil.copytree(finished_batch, out)
    results = out / "results.csv"
    damage(results)
    before = results.read_bytes() if results.is_file() else None
    argv = ["batch", "single_wall", "--seeds", "0,1", "--steps", "2", "--out", str(out)]
    code = main(argv)
    err = capsys.readouterr().err
    # the one error line (two seeds of a seed-free world also print the seed warning first)
    errors = [line for line in err.splitlines() if "WARNING" not in line]
    assert code == 2 and len(errors) == 1 and "Traceback" not in err
    assert "results.csv" in errors[0] and fragment in errors[0]
    if before is not None:
        assert results.read_bytes() == before  # never overwritten


def test_a_cell_cut_with_its_newline_kept_is_detected_and_rerun(tmp_path: Path) -> None:
    path = tmp_path / "r.csv"
    cols = ("world", "tracker", "seed", "status", "x")
    rf = ResultsFile(path, cols)
    rf.append({"world": "w", "tracker": "t", "seed": 0, "status": "ok", "x": 1.5})
    rf.append({"world": "w", "tracker": "t", "seed": 1, "status": "ok", "x": 1.5})
    text = path.read_text()
    cut = text[: text.rindex("1.5")] + "1." + text[text.rindex("1.5") + 3 :]  # newline kept
    path.write_text(cut.split(",1.,")[0] + ",1.\n")
    again = ResultsFile(path, cols)
    assert [r["seed"] for r in again.rows] == [0]  # the cut row is not a finished episode
    assert again.dropped == [3]


def test_world_names_never_lead_outside_out(tmp_path: Path, monkeypatch) -> None:
    """Names are validated at load; a world built in code with a hostile name still has its
    error log and recording inside ``--out`` under a safe file name."""
    (tmp_path / "boom_tracker.py").write_text(BOOM_TRACKER)
    monkeypatch.syspath_prepend(str(tmp_path))
    plan = plan_batch(
        ["single_wall"],
        ["boom"],
        [0],
        steps=5,
        extra_trackers={"boom": "boom_tracker:HangTracker"},
        record="failed",
    )
    hostile = dataclasses.replace(plan.worlds[0], name="../../escape")
    plan = dataclasses.replace(
        plan, episodes=tuple(dataclasses.replace(e, world=hostile) for e in plan.episodes)
    )
    out = tmp_path / "deep" / "out"
    out.parent.mkdir()
    executor = LocalExecutor(1)
    try:
        report = run_batch(plan, out, executor, progress=False, log=lambda _: None)
    finally:
        executor.close()
    assert report.failed == 1
    stem = safe_stem("../../escape", "boom", 0)
    assert "/" not in stem and not stem.startswith(".")
    assert (out / "errors" / f"{stem}.txt").is_file()
    assert (out / "recordings" / f"{stem}.rrd").is_file()
    outside = [
        p
        for p in tmp_path.rglob("*")
        if p.is_file()
        and out not in p.parents
        and p.name != "boom_tracker.py"
        and "__pycache__" not in p.parts
    ]
    assert outside == []


def test_inside_refuses_paths_that_leave_their_directory(tmp_path: Path) -> None:
    from aerial_vantage.bounds import inside

    assert inside(tmp_path, tmp_path / "a" / "b.txt") == tmp_path / "a" / "b.txt"
    for bad in (tmp_path / ".." / "x", Path("/etc/passwd")):
        with pytest.raises(UserError, match="outside"):
            inside(tmp_path, bad)
