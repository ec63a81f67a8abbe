"""Procedural layouts from the command line: ``generate`` writes a world file that loads back
exactly; ``batch --generate`` runs generated worlds and saves them for sharing."""

from __future__ import annotations

import csv
import dataclasses
from pathlib import Path

import pytest

from aerial_vantage.cli import main
from aerial_vantage.experiment.batch import derived_seed, generated_name, generated_worlds
from aerial_vantage.world.generator import generate_world
from aerial_vantage.world.world_file import load_world


def without_source(world):
    return dataclasses.replace(world, source="")


def test_generate_writes_a_world_file_that_round_trips(tmp_path: Path, capsys) -> None:
    path = tmp_path / "city7.toml"
    assert main(["generate", "--seed", "7", "--out", str(path)]) == 0
    assert "generated_7" in capsys.readouterr().out
    loaded = load_world(path)  # validates: placements, speeds, every key
    assert without_source(loaded) == without_source(generate_world(7))
    assert len(loaded.buildings) > 10 and len(loaded.target.waypoints) == 5


def test_generate_options_and_stdout(tmp_path: Path, capsys) -> None:
    assert (
        main(["generate", "--seed", "3", "--blocks", "4", "6", "--legs", "3", "--name", "mine"])
        == 0
    )
    text = capsys.readouterr().out
    path = tmp_path / "mine.toml"
    path.write_text(text)
    world = load_world(path)
    assert world.name == "mine" and len(world.target.waypoints) == 3
    assert without_source(world) == dataclasses.replace(
        without_source(generate_world(3, blocks=(4, 6), legs=3)), name="mine"
    )


@pytest.mark.parametrize(
    ("args", "fragment"),
    [
        (["--seed", "1", "--out", "x.txt"], ".toml"),
        (["--seed", "1", "--out", "no/such/dir/x.toml"], "does not exist"),
        (["--seed", "1", "--blocks", "2", "2"], "blocks"),
    ],
)
def test_generate_bad_arguments(args, fragment, capsys) -> None:
    assert main(["generate", *args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and fragment in err[0]


def test_generate_does_not_overwrite_without_force(tmp_path: Path, capsys) -> None:
    path = tmp_path / "w.toml"
    path.write_text("keep")
    assert main(["generate", "--seed", "1", "--out", str(path)]) == 2
    assert path.read_text() == "keep"
    assert main(["generate", "--seed", "1", "--out", str(path), "--force"]) == 0
    assert load_world(path).name == "generated_1"


def test_generated_world_seeds_are_derived_and_stable() -> None:
    assert generated_name(7, 12) == "gen7_0012"
    seeds = [derived_seed(7, k) for k in range(20)]
    assert len(set(seeds)) == 20 and seeds == [derived_seed(7, k) for k in range(20)]
    assert derived_seed(8, 0) != derived_seed(7, 0)
    two, three = generated_worlds(2, 7), generated_worlds(3, 7)
    assert three[:2] == two  # adding worlds never changes the earlier ones
    assert [w.name for w in three] == ["gen7_0000", "gen7_0001", "gen7_0002"]
    assert without_source(two[1]).buildings == generate_world(derived_seed(7, 1)).buildings


def test_batch_generate_runs_and_saves_the_worlds(tmp_path: Path, capsys) -> None:
    out = tmp_path / "out"
    rc = main(
        [
            "batch",
            "--generate",
            "2",
            "--generator-seed",
            "7",
            "--trackers",
            "servo",
            "--seeds",
            "0",
            "--steps",
            "5",
            "--jobs",
            "2",
            "--out",
            str(out),
            "--no-plots",
            "--quiet",
        ]
    )
    assert rc == 0, capsys.readouterr().err
    with (out / "results.csv").open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert sorted(r["world"] for r in rows) == ["gen7_0000", "gen7_0001"]
    assert all(r["status"] == "ok" and r["steps"] == "5" for r in rows)
    for world in generated_worlds(2, 7):
        saved = load_world(out / "worlds" / f"{world.name}.toml")
        assert without_source(saved) == without_source(world)
