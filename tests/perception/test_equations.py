"""The perception and sensing rows of docs/equations.md name functions that exist and cite
their equation in their docstring."""

from __future__ import annotations

import importlib
import re
from pathlib import Path

EQUATIONS = Path(__file__).resolve().parents[2] / "docs" / "equations.md"


def _rows(section: str) -> list[list[str]]:
    text = EQUATIONS.read_text().split(f"## {section}\n", 1)[1].split("\n## ", 1)[0]
    rows = [line for line in text.splitlines() if line.startswith("|")][2:]  # past the header
    return [[cell.strip() for cell in row.strip().strip("|").split("|")] for row in rows]


def test_each_perception_and_sensing_equation_names_a_function_citing_it():
    rows = _rows("Perception and sensing")
    assert len(rows) >= 5
    for equation, function, _note in rows:
        module, name = function.strip("`").split(":")
        doc = getattr(importlib.import_module(module), name).__doc__ or ""
        cited = re.match(r"(section|eq\.) [0-9]+(\.[0-9]+)+", equation)
        assert cited, equation
        assert cited.group(0) in " ".join(doc.split()), (function, cited.group(0))
