"""What a tracker's parameters are: name, default, unit and meaning, read from its code.

A tracker's parameters are the fields of the frozen dataclass its ``__init__`` takes as
``params`` (``VantageParams``, ``ServoParams``, ...); each field's docstring (the string
under it) says what it means and, in its first parenthesis, its unit ("Gap-zone half-width
δ (m), eq. 3.21."). :func:`tracker_parameters` reads them with :mod:`ast`,
so the listing of ``aerial-vantage trackers`` is the code's own documentation.
"""

from __future__ import annotations

import ast
import dataclasses
import inspect
import re
import textwrap
import types
import typing
from dataclasses import dataclass
from typing import Any

UNIT = re.compile(r"^(?:m|s|rad|deg|ms|m/s|m/s\^2|m\^2/s|1/s|1/m|rad/s|Hz)$")
"""What a field docstring's first parenthesis must hold to be read as a unit."""
MEANING_CHARS = 96
"""Longest one-line meaning listed."""


@dataclass(frozen=True)
class ParamInfo:
    """One tracker parameter."""

    name: str
    default: Any
    """Its default value (its type is the type a value must have)."""
    unit: str
    """SI unit, or ``""`` for a dimensionless value, a count or a choice."""
    meaning: str
    """The first sentence of its docstring, without the unit."""


def params_class(tracker_cls: type) -> type | None:
    """The parameter dataclass of ``tracker_cls`` (the type of its ``__init__``'s ``params``
    argument, ``X | None`` unwrapped), or None if it has none."""
    try:
        hints = typing.get_type_hints(tracker_cls.__init__)  # type: ignore[misc]
    except Exception:  # noqa: BLE001 - a custom tracker's hints may not resolve
        return None
    hint = hints.get("params")
    if isinstance(hint, types.UnionType) or typing.get_origin(hint) is typing.Union:
        options = [a for a in typing.get_args(hint) if a is not type(None)]
        hint = options[0] if len(options) == 1 else None
    return hint if isinstance(hint, type) and dataclasses.is_dataclass(hint) else None


def _field_docstrings(cls: type) -> dict[str, str]:
    """Field name -> the string literal under it, over ``cls`` and its dataclass bases."""
    docs: dict[str, str] = {}
    for klass in reversed(cls.__mro__):
        if not dataclasses.is_dataclass(klass):
            continue
        try:
            source = textwrap.dedent(inspect.getsource(klass))
        except (OSError, TypeError):
            continue
        body = ast.parse(source).body[0]
        if not isinstance(body, ast.ClassDef):
            continue
        for stmt, after in zip(body.body, body.body[1:], strict=False):
            if (
                isinstance(stmt, ast.AnnAssign)
                and isinstance(stmt.target, ast.Name)
                and isinstance(after, ast.Expr)
                and isinstance(after.value, ast.Constant)
                and isinstance(after.value.value, str)
            ):
                docs[stmt.target.id] = after.value.value
    return docs


def unit_and_meaning(doc: str) -> tuple[str, str]:
    """The unit in the first parenthesis of ``doc`` (if it is one) and its first sentence,
    without that parenthesis, on one line."""
    text = " ".join(doc.split())
    unit = ""
    match = re.search(r"\s?\(([^()]*)\)", text)
    if match is not None:
        first = match.group(1).split(" ")[0]
        if UNIT.match(first):
            unit = first
            if first == match.group(1):
                text = text[: match.start()] + text[match.end() :]
    text = re.sub(r":[a-z]+:`~?([^`]*)`", r"\1", text).replace("``", "")
    sentence = first_sentence(text)
    if len(sentence) > MEANING_CHARS:
        sentence = sentence[: MEANING_CHARS - 3].rstrip() + "..."
    return unit, sentence


ABBREVIATIONS = ("eq", "eqs", "sec", "e.g", "i.e", "cf", "fig", "figs", "vs")
"""Words whose full stop does not end a sentence."""


def first_sentence(text: str) -> str:
    """``text`` up to the first full stop or semicolon that ends a sentence."""
    for match in re.finditer(r"[.;](\s|$)", text):
        word = re.split(r"[\s(]", text[: match.start()])[-1].lower()
        if text[match.start()] == "." and word in ABBREVIATIONS:
            continue
        return text[: match.start()]
    return text.rstrip(".;")


def tracker_parameters(tracker_cls: type) -> list[ParamInfo]:
    """The parameters of ``tracker_cls`` in field order (empty if it has no parameter
    dataclass)."""
    cls = params_class(tracker_cls)
    if cls is None:
        return []
    docs = _field_docstrings(cls)
    out = []
    for f in dataclasses.fields(cls):
        if f.default is not dataclasses.MISSING:
            default = f.default
        elif f.default_factory is not dataclasses.MISSING:
            default = f.default_factory()
        else:
            default = None
        unit, meaning = unit_and_meaning(docs.get(f.name, ""))
        out.append(ParamInfo(f.name, default, unit, meaning))
    return out


def parameter_names(tracker_cls: type) -> list[str] | None:
    """The parameter names of ``tracker_cls``, or None if they are not known (a custom
    tracker without a parameter dataclass checks its own)."""
    cls = params_class(tracker_cls)
    return None if cls is None else [f.name for f in dataclasses.fields(cls)]
