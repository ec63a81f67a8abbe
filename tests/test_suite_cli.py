"""`aerial-vantage suite` end to end on short episodes: the outputs, resume, a drawn episode
rerun alone from its world file, and bad input."""

from __future__ import annotations

import csv
import json

import pytest

from aerial_vantage.cli import main
from aerial_vantage.experiment.results_file import parse_cell
from aerial_vantage.world.world_file import load_world


def read_rows(path):
    with path.open(newline="", encoding="utf-8") as fh:
        return [{k: parse_cell(v) for k, v in row.items()} for row in csv.DictReader(fh)]


@pytest.fixture(scope="module")
def suite_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("suite") / "run"
    argv = [
        "suite", "quick", "--trackers", "vantage,servo", "--families", "corner_hug,stealth",
        "--episodes", "2", "--steps", "12", "--jobs", "2", "--quiet", "--out", str(out),
    ]  # fmt: skip
    assert main(argv) == 0
    return out, argv


def test_suite_writes_results_worlds_summary_and_plots(suite_run):
    out, _ = suite_run
    rows = read_rows(out / "results.csv")
    # corner_hug: 2 episodes x (vantage, servo); stealth: 2 x (vantage2d, servo2d, stealth2d).
    assert len(rows) == 2 * 2 + 2 * 3
    assert all(r["status"] == "ok" for r in rows)
    assert {r["family"] for r in rows} == {"corner_hug", "stealth"}
    stealth = [r for r in rows if r["family"] == "stealth"]
    assert {r["tracker"] for r in stealth} == {"vantage2d", "servo2d", "stealth2d"}
    assert all(r["exposure_slack"] == 1.5 for r in stealth), "one common slack"
    for r in rows:
        lost = r["lost_blocked_steps"] + r["lost_range_steps"] + r["lost_fov_steps"]
        assert lost == r["steps"] - r["visible_steps"]
    worlds = sorted(p.name for p in (out / "worlds").glob("*.toml"))
    assert worlds == [f"{f}-00{k}.toml" for f in ("corner_hug", "stealth") for k in (0, 1)]
    summary = (out / "summary.md").read_text(encoding="utf-8")
    assert all(name in summary.lower() for name in ("corner_hug", "stealth", "pooled"))
    with (out / "summary.csv").open(newline="", encoding="utf-8") as fh:
        table = list(csv.DictReader(fh))
    assert {(r["family"], r["tracker"]) for r in table} >= {
        ("corner_hug", "vantage"),
        ("stealth", "stealth2d"),
        ("pooled", "vantage"),
    }
    assert (out / "paired_differences.png").stat().st_size > 0


def test_suite_resumes_without_rerunning(suite_run, capsys):
    out, argv = suite_run
    before = (out / "results.csv").read_bytes()
    assert main(argv) == 0
    assert "0 run(s)" in capsys.readouterr().out
    assert (out / "results.csv").read_bytes() == before


def test_run_suite_in_python_gives_the_command_line_s_episodes(suite_run, tmp_path):
    from aerial_vantage import run_suite

    out, _ = suite_run
    lines: list[str] = []
    run = run_suite(
        "quick",
        tmp_path / "api",
        ["vantage", "servo"],
        families=["corner_hug"],
        episodes=2,
        steps=12,
        jobs=1,
        plots=False,
        log=lines.append,
    )
    assert (run.report.ran, run.report.failed) == (4, 0)
    assert lines and lines[0].startswith("suite quick: 1 family(ies), 2 episode(s)")
    key = ("world", "tracker", "seed")
    cli_rows = {tuple(r[k] for k in key): r for r in read_rows(out / "results.csv")}
    api_rows = read_rows(tmp_path / "api" / "results.csv")
    assert len(api_rows) == 4
    for r in api_rows:
        theirs = cli_rows[tuple(r[k] for k in key)]
        assert (r["visible_steps"], r["trajectory_digest"]) == (
            theirs["visible_steps"],
            theirs["trajectory_digest"],
        )
    pooled = run.summary.get("pooled", "vantage")
    assert pooled.n_ok == 2 and pooled.paired is not None
    assert (tmp_path / "api" / "summary.md").is_file()
    assert not (tmp_path / "api" / "paired_differences.png").exists()


def test_run_suite_refuses_an_unknown_tracker_before_running(tmp_path):
    from aerial_vantage import UserError, run_suite

    with pytest.raises(UserError, match="unknown tracker 'nope'"):
        run_suite("quick", tmp_path / "x", ["vantage", "nope"])
    assert not (tmp_path / "x").exists()


def test_a_drawn_episode_reruns_alone_from_its_world_file(suite_run, tmp_path):
    out, _ = suite_run
    row = next(
        r
        for r in read_rows(out / "results.csv")
        if r["world"] == "corner_hug-001" and r["tracker"] == "vantage"
    )
    metrics = tmp_path / "m.json"
    world = out / "worlds" / "corner_hug-001.toml"
    argv = ["run", str(world), "--tracker", "vantage", "--seed", str(row["seed"])]
    assert main([*argv, "--steps", "12", "--quiet", "--metrics", str(metrics)]) == 0
    m = json.loads(metrics.read_text(encoding="utf-8"))
    assert m["visible_steps"] == row["visible_steps"]
    assert m["min_separation"] == row["min_separation"]


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["suite", "no_such_suite"], "no_such_suite"),
        (["suite", "quick", "--families", "nope"], "nope"),
        (["suite", "quick", "--trackers", "warp"], "warp"),
        (["suite", "quick", "--trackers", "vantage2d", "--families", "corner_hug"], "corner_hug"),
        (["suite", "quick", "--set", "sensor.detector=clusterx"], "sensor.detector"),
        (["suite", "quick", "--set", "world.x=1"], "'world'"),
        (["suite", "quick", "--set", "odometry_sigma=1"], "TABLE.KEY=VALUE"),
        (["suite", "quick", "--set", "tracker.odometry_sigma=-1"], "tracker.odometry_sigma"),
    ],
)
def test_suite_bad_arguments_exit_2_in_one_line(argv, needle, tmp_path, capsys):
    code = main([*argv, "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert needle in err and "\n" not in err and "Traceback" not in err


def test_a_bad_suite_file_names_file_and_key(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "b"\n[[family]]\nname = "f"\ncity = { fill = [0.9, 0.1] }\n')
    assert main(["suite", str(bad), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert "bad.toml" in err and "family[0].city.fill" in err and "\n" not in err


def test_the_sensing_suite_runs_its_movers_detector_and_odometry_families(tmp_path):
    """Every family of ``suites/sensing.toml`` runs to the end on short episodes, and its
    drawn world files load with what the family asks for."""
    out = tmp_path / "sensing"
    argv = ["suite", "sensing", "--trackers", "servo", "--episodes", "2", "--steps", "12"]
    assert main([*argv, "--jobs", "1", "--no-plots", "--quiet", "--out", str(out)]) == 0
    rows = read_rows(out / "results.csv")
    assert len(rows) == 3 * 2 and all(r["status"] == "ok" for r in rows)
    assert {r["family"] for r in rows} == {"movers", "movers_cluster", "odometry"}
    for k in range(2):
        movers = load_world(out / "worlds" / f"movers_cluster-00{k}.toml")
        assert len(movers.movers) >= 5 and movers.sensor.detector == "cluster"
        odometry = load_world(out / "worlds" / f"odometry-00{k}.toml")
        assert (odometry.tracker.odometry_sigma, odometry.tracker.odometry_drift) == (0.05, 0.02)


def test_suites_lists_the_bundled_suites(capsys):
    assert main(["suites"]) == 0
    text = capsys.readouterr().out
    assert "standard" in text and "corner_hug" in text and "planar_diffdrive" in text


def test_batch_warns_when_seeds_change_nothing_and_writes_paired_statistics(tmp_path, capsys):
    out = tmp_path / "b"
    argv = ["batch", "single_wall", "--trackers", "vantage,servo", "--seeds", "0:2"]
    assert main([*argv, "--steps", "8", "--jobs", "1", "--quiet", "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert "its 2 seeds will fly the same episode" in err
    assert "seed 0, seed 1 flew identical trajectories" in err
    paired = (out / "paired.md").read_text(encoding="utf-8")
    assert "reference: servo" in paired and "vantage" in paired
    assert (out / "paired.csv").exists()


def test_set_writes_a_key_into_every_drawn_world_and_leaves_the_rest_as_drawn():
    from dataclasses import replace

    from aerial_vantage.experiment.suite import plan_suite
    from aerial_vantage.experiment.suite_parse import load_suite

    suite = load_suite("quick")
    plain = plan_suite(suite, ["servo"], families=["corner_hug"], episodes=2)
    sets = ["sensor.detector=cluster", "tracker.odometry_sigma=0.05"]
    changed = plan_suite(suite, ["servo"], families=["corner_hug"], episodes=2, sets=sets)
    for a, b in zip(plain.batch.worlds, changed.batch.worlds, strict=True):
        assert (b.sensor.detector, b.tracker.odometry_sigma) == ("cluster", 0.05)
        assert b.name == a.name and b.source == a.source
        assert replace(b, sensor=a.sensor, tracker=a.tracker) == a
        assert replace(b.tracker, odometry_sigma=a.tracker.odometry_sigma) == a.tracker
    seeds = [(e.world.name, e.seed) for e in plain.batch.episodes]
    assert seeds == [(e.world.name, e.seed) for e in changed.batch.episodes]


def test_a_bare_param_is_the_one_tracker_s_and_an_error_with_several():
    """`suite S --trackers vantage --param KEY=VALUE`, as `batch` takes it; with several
    trackers run a bare key is ambiguous and refused, naming the form expected."""
    from aerial_vantage import UserError
    from aerial_vantage.experiment.suite import plan_suite
    from aerial_vantage.experiment.suite_parse import load_suite

    suite = load_suite("quick")
    one = plan_suite(suite, ["vantage"], families=["corner_hug"], episodes=1, params=["horizon=1"])
    prefixed = plan_suite(
        suite, ["vantage"], families=["corner_hug"], episodes=1, params=["vantage.horizon=1"]
    )
    assert one.batch.trackers == prefixed.batch.trackers == ("vantage[horizon=1]",)
    with pytest.raises(UserError, match=r"expected TRACKER\.KEY=VALUE \(with several trackers\)"):
        plan_suite(suite, ["vantage", "servo"], families=["corner_hug"], params=["horizon=1"])


def test_out_is_created_with_its_missing_parents_as_the_quickstart_asks(tmp_path, monkeypatch):
    # The README's Quickstart: `aerial-vantage suite quick --out runs/quick` in a fresh clone,
    # where runs/ does not exist yet.
    monkeypatch.chdir(tmp_path)
    argv = ["suite", "quick", "--trackers", "servo", "--families", "corner_hug",
            "--episodes", "1", "--steps", "5", "--jobs", "1", "--quiet", "--no-plots",
            "--out", "runs/quick"]  # fmt: skip
    assert main(argv) == 0
    assert (tmp_path / "runs" / "quick" / "results.csv").is_file()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["runs"]
