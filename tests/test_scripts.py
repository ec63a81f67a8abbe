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


def test_measure_estimator_reports_the_three_estimators():
    """scripts/measure_estimator.py on one short episode: a row per estimator, with the
    position and velocity errors counted on the same steps; both filters flown in the
    closed loop; the velocity errors of the family on their own line."""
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
            "--by-family",
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    rows = {line.split()[0]: line.split() for line in proc.stdout.splitlines()[2:5]}
    assert sorted(rows) == ["centroid", "imm", "kalman"]
    assert rows["centroid"][1] == rows["kalman"][1] == rows["imm"][1] and int(rows["imm"][1]) > 0
    assert rows["centroid"][5] == rows["kalman"][5] == rows["imm"][5]
    assert "closed loop, mean visible fraction: centroid" in proc.stdout
    assert "closed loop, imm against centroid" in proc.stdout and "of 1 episodes" in proc.stdout
    assert f"velocity error median / p95, corner_hug ({rows['imm'][5]}): centroid" in proc.stdout
    # the references: the true velocity one scan late, and extrapolated by its acceleration
    (ref,) = [line for line in proc.stdout.splitlines() if line.startswith("references")]
    late = ref.split("late ")[1].split(",")[0].split(" / ")
    assert 0.0 <= float(late[0]) <= float(late[1]) and "late + accel " in ref


def test_compare_suite_runs_pairs_the_episodes_of_two_runs(tmp_path):
    """scripts/compare_suite_runs.py: B - A per family and pooled, on hand-made results."""
    columns = [
        "tracker", "tracker_params", "family", "world", "seed", "status", "visible_fraction",
        "visible_steps",
    ]  # fmt: skip
    runs = {
        "a": [("f", "w0", "0.50"), ("f", "w1", "0.80"), ("g", "w2", "1.00")],
        "b": [("f", "w0", "0.70"), ("f", "w1", "0.80"), ("g", "w2", "0.90")],
    }
    for name, rows in runs.items():
        (tmp_path / name).mkdir()
        with (tmp_path / name / "results.csv").open("w", newline="") as fh:
            writer = csv.writer(fh)
            writer.writerow(columns)
            for family, world, visible in rows:
                steps = str(round(100 * float(visible)))  # of 100
                writer.writerow(["vantage", "", family, world, "7", "ok", visible, steps])
            writer.writerow(["vantage", "", "f", "w9", "7", "error", "", ""])  # left out
    proc = subprocess.run(
        [sys.executable, str(SCRIPTS / "compare_suite_runs.py"), str(tmp_path / "a"),
         str(tmp_path / "b"), "--labels", "old", "new"],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    table = {
        line.split("|")[1].strip(): [c.strip() for c in line.split("|")[2:-1]]
        for line in proc.stdout.splitlines()
        if line.startswith("| ") and not line.startswith("| family")
    }
    assert table["f"][:3] == ["2", "65.0", "75.0"] and table["f"][4] == "1/1/0"
    assert table["f"][3].startswith("+10.0")
    assert table["g"][:3] == ["1", "100.0", "90.0"] and table["g"][4] == "0/0/1"
    assert table["pooled"][:3] == ["3", "76.7", "80.0"] and table["pooled"][4] == "1/1/1"
    # A variant is named in results.csv with its parameters, and paired by that name.
    rows = (tmp_path / "b" / "results.csv").read_text().splitlines()
    variant = [rows[0]] + [
        r.replace("vantage,,", 'vantage[newton_steps=0],"{""newton_steps"": 0}",', 1)
        for r in rows[1:]
    ]
    (tmp_path / "b" / "results.csv").write_text("\n".join(variant) + "\n")
    proc = subprocess.run(
        [sys.executable, str(SCRIPTS / "compare_suite_runs.py"), str(tmp_path / "a"),
         str(tmp_path / "b"), "--tracker-b", "vantage[newton_steps=0]"],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert "| pooled | 3 | 76.7 | 80.0 |" in proc.stdout
