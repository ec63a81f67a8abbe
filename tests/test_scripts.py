"""The reproduction scripts run headless end to end and write their plots."""

from __future__ import annotations

import argparse
import csv
import os
import subprocess
import sys
from pathlib import Path

import pytest

SCRIPTS = Path(__file__).resolve().parent.parent / "scripts"


@pytest.mark.parametrize(
    "script",
    [
        "reproduce_fig5_14.py",
        "reproduce_fig5_15.py",
        "reproduce_table3_1.py",
        "reproduce_table3_2.py",
    ],
)
def test_reproduction_script_writes_its_figure(script, tmp_path):
    proc = subprocess.run(
        [sys.executable, str(SCRIPTS / script), "--steps", "25", "--out", str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=300,
        env={**os.environ, "MPLBACKEND": "Agg"},
    )
    assert proc.returncode == 0, proc.stderr
    assert "visible" in proc.stdout and "vantage" in proc.stdout and "servo" in proc.stdout
    png = next(tmp_path.glob("*.png"))
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000


def test_table4_1_prints_both_exposures(tmp_path):
    """Table 4.1: every row, with the raw line-of-sight count beside the stealth metric."""
    out = tmp_path / "t41.csv"
    proc = subprocess.run(
        [
            sys.executable,
            str(SCRIPTS / "reproduce_table4_1.py"),
            "--steps",
            "15",
            "--csv",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    assert "| LoS | Exposed (> L) |" in proc.stdout
    rows = list(csv.DictReader(out.open()))
    assert [r["environment"] for r in rows][:2] == ["Corridor", "Corridor (L = V x 0.1 s)"]
    assert len(rows) == 7
    for r in rows:
        assert int(r["steps"]) == 15 and 0 <= int(r["exposed"]) <= int(r["los"]) <= 15


def test_reproduction_scripts_create_their_output_directory(tmp_path):
    """--out names a directory that is created if missing (a run must not be lost to it at
    the end); a file there is refused up front with a message naming it."""
    sys.path.insert(0, str(SCRIPTS))
    try:
        from _plotting import output_dir
    finally:
        sys.path.remove(str(SCRIPTS))

    made = output_dir(str(tmp_path / "a" / "b"))
    assert made.is_dir()
    (tmp_path / "f").write_text("x")
    with pytest.raises(argparse.ArgumentTypeError, match="is a file"):
        output_dir(str(tmp_path / "f"))


def test_env_example_runs_both_policies():
    proc = subprocess.run(
        [sys.executable, str(SCRIPTS / "env_example.py"), "--world", "single_wall", "--steps", "8"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    assert [line.split()[0] for line in lines] == ["random", "vantage"]
    assert lines[1].endswith("collisions 0  steps 8")  # vantage flies the whole episode


def test_measure_estimator_reports_both_estimators():
    """scripts/measure_estimator.py on one short episode: a row per estimator, with the
    position and velocity errors counted on the same steps."""
    proc = subprocess.run(
        [
            sys.executable,
            str(SCRIPTS / "measure_estimator.py"),
            "--families",
            "corner_hug",
            "--episodes",
            "1",
            "--steps",
            "12",
            "--closed-loop",
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    rows = {line.split()[0]: line.split() for line in proc.stdout.splitlines()[2:4]}
    assert sorted(rows) == ["centroid", "kalman"]
    assert rows["centroid"][1] == rows["kalman"][1] and int(rows["kalman"][1]) > 0
    assert rows["centroid"][5] == rows["kalman"][5]
    assert "closed loop, mean visible fraction: centroid" in proc.stdout
    assert "of 1 episodes" in proc.stdout
