"""docs/equations.md: every function it names exists and cites its row's equation."""

from __future__ import annotations

import importlib
import inspect
import re
from pathlib import Path

import pytest

TABLE = Path(__file__).resolve().parents[1] / "docs" / "equations.md"

_FUNCTION = re.compile(r"`(aerial_vantage(?:\.\w+)+):(\w+)`")
_CITATION = re.compile(r"\b[Ee]qs?\.\s*(\d+\.\d+(?:\s*(?:-|–|,|/|and)\s*\d+\.\d+)*)")


def table_rows(text: str) -> list[tuple[str, str, list[tuple[str, str]]]]:
    """(section, equation, [(module, function), ...]) for every table row naming a function."""
    rows, section = [], ""
    for line in text.splitlines():
        if line.startswith("## "):
            section = line[3:].strip()
        cells = (
            [c.strip() for c in line.strip().strip("|").split("|")] if line.startswith("|") else []
        )
        if line.startswith("|") and re.fullmatch(r"\d+\.\d+", cells[0]):
            rows.append((section, cells[0], _FUNCTION.findall(line)))
    return rows


def cited_equations(doc: str) -> set[str]:
    """The equation numbers a docstring cites: "eq. 5.7", "eqs. 3.6, 3.9", "eqs. 3.16-3.17"."""
    cited = set()
    for match in _CITATION.finditer(doc):
        tokens = re.findall(r"\d+\.\d+|-|–", match.group(1))
        for i, token in enumerate(tokens):
            if token in "-–":
                (c0, n0), (c1, n1) = (tokens[i - 1].split("."), tokens[i + 1].split("."))
                if c0 == c1:
                    cited |= {f"{c0}.{k}" for k in range(int(n0), int(n1) + 1)}
            else:
                cited.add(token)
    return cited


ROWS = table_rows(TABLE.read_text(encoding="utf-8"))
CASES = [(eq, module, name) for _, eq, functions in ROWS for module, name in functions]


def test_the_citation_parser_expands_ranges_and_lists():
    doc = "Eq. 5.7 and eqs. 3.16-3.18, also eqs. 3.6, 3.9 / 5.2 (not 4.1)."
    assert cited_equations(doc) == {"5.7", "3.16", "3.17", "3.18", "3.6", "3.9", "5.2"}


def test_the_table_has_a_tracking_section_and_one_row_per_equation():
    tracking = [eq for section, eq, functions in ROWS if section == "Tracking" and functions]
    assert {"3.6", "3.20", "3.24", "4.2", "5.4", "5.7", "5.10", "5.12"} <= set(tracking)
    first_table = []
    for line in TABLE.read_text(encoding="utf-8").split("## Tracking")[1].splitlines():
        if line.startswith("Reference versions"):
            break
        if re.match(r"\|\s*\d+\.\d+\s*\|", line):
            first_table.append(line.split("|")[1].strip())
    assert len(first_table) == len(set(first_table)), "an equation has two rows"
    assert "## Perception and sensing" in TABLE.read_text(encoding="utf-8")


@pytest.mark.parametrize(("equation", "module", "name"), CASES)
def test_named_function_exists_and_cites_its_equation(equation, module, name):
    obj = getattr(importlib.import_module(module), name, None)
    assert obj is not None, f"{module}:{name} does not exist"
    doc = inspect.getdoc(obj) or ""
    if inspect.isclass(obj):  # a class may cite it in its methods' docstrings
        doc += "".join(inspect.getdoc(m) or "" for _, m in inspect.getmembers(obj, callable))
    assert equation in cited_equations(doc), f"{module}:{name} does not cite eq. {equation}"
