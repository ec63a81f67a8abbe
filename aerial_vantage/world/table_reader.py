"""Reading one TOML table of a world (or suite) file: typed values, and errors that name
the file, the dotted key and what was expected.

:class:`_Table` hands out typed values (numbers within their
:mod:`~aerial_vantage.bounds`, integers, strings from a list of choices, vectors of finite
coordinates), reads a dataclass's declared keys by their :class:`~aerial_vantage.config.Key`
(:meth:`_Table.fields`) and rejects unknown keys when the table is opened; :func:`_vector`,
:func:`_is_number` and :func:`_show` are its pieces, also used by the table parsers of
:mod:`aerial_vantage.world.world_tables` and :mod:`aerial_vantage.experiment.suite_parse`.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

from aerial_vantage import bounds
from aerial_vantage.config import KEY
from aerial_vantage.errors import WorldFileError

_REQUIRED = object()
"""Marks a key without a default."""


def _show(value: Any) -> str:
    """A short repr of a user's value for an error message."""
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


class _Table:
    """One TOML table being read: hands out typed values and names their dotted keys in
    errors. Unknown keys are rejected when the table is opened (a misspelt key is the most
    useful thing to report)."""

    def __init__(self, data: Any, source: str, prefix: str, known: tuple[str, ...] | None) -> None:
        if not isinstance(data, dict):
            raise WorldFileError(source, prefix or None, f"expected a table, got {_show(data)}")
        self.data, self.source, self.prefix = data, source, prefix
        if known is not None:
            for key in data:
                if key not in known:
                    raise WorldFileError(
                        source, self.key(key), f"unknown key; expected one of {', '.join(known)}"
                    )

    def key(self, name: str) -> str:
        return f"{self.prefix}.{name}" if self.prefix else name

    def error(self, name: str, expected: str) -> WorldFileError:
        return WorldFileError(self.source, self.key(name), expected)

    def get(self, name: str, default: Any, what: str) -> Any:
        if name in self.data:
            return self.data[name]
        if default is _REQUIRED:
            raise self.error(name, f"missing required key; expected {what}")
        return default

    def number(
        self, name: str, default: Any = _REQUIRED, *, what: str = "a number", check=None
    ) -> float:
        """A float (integers accepted, bools not) for which ``check`` (a predicate) holds."""
        value = self.get(name, default, what)
        if not _is_number(value) or (check is not None and not check(value)):
            raise self.error(name, f"expected {what}, got {_show(value)}")
        return float(value)

    def bounded(
        self, name: str, default: Any = _REQUIRED, bound: bounds.Bound | None = None
    ) -> Any:
        """A number within ``bound`` (by default the
        :data:`~aerial_vantage.bounds.WORLD_BOUNDS` entry of the dotted key): an int for an
        integer bound, else a float."""
        bound = bound or bounds.WORLD_BOUNDS[self.key(name)]
        value = self.get(name, default, bound.describe())
        problem = bound.problem(value)
        if problem is None and bound.integer and not isinstance(value, int):
            problem = f"expected {bound.describe()}, got {_show(value)}"
        if problem is not None:
            raise self.error(name, problem)
        return int(value) if bound.integer else float(value)

    def positive(self, name: str, default: Any = _REQUIRED, unit: str = "") -> float:
        return self.number(name, default, what=f"a positive number{unit}", check=lambda v: v > 0)

    def integer(
        self, name: str, default: Any = _REQUIRED, *, what: str = "an integer", check=None
    ) -> int:
        value = self.get(name, default, what)
        if (
            isinstance(value, bool)
            or not isinstance(value, int)
            or (check is not None and not check(value))
        ):
            raise self.error(name, f"expected {what}, got {_show(value)}")
        return value

    def string(
        self, name: str, default: Any = _REQUIRED, *, choices: tuple[str, ...] | None = None
    ) -> str:
        what = f"one of {', '.join(repr(c) for c in choices)}" if choices else "a string"
        value = self.get(name, default, what)
        if not isinstance(value, str) or (choices is not None and value not in choices):
            raise self.error(name, f"expected {what}, got {_show(value)}")
        return value

    def boolean(self, name: str, default: Any = _REQUIRED) -> bool:
        value = self.get(name, default, "true or false")
        if not isinstance(value, bool):
            raise self.error(name, f"expected true or false, got {_show(value)}")
        return value

    def vector(self, name: str, n: int, default: Any = _REQUIRED, *, what: str) -> tuple:
        """A list of ``n`` finite numbers, as a tuple of floats."""
        return _vector(self.get(name, default, what), n, self.source, self.key(name), what)

    def declared(self, cls: type, name: str) -> Any:
        """The value of ``cls``'s field ``name`` as its :class:`~aerial_vantage.config.Key`
        declares it (the field's default when the key is absent, if it has one)."""
        f = _fields(cls)[name]
        spec = f.metadata[KEY]
        default = _REQUIRED if f.default is dataclasses.MISSING else f.default
        if spec.kind == "bounded":
            return self.bounded(name, default, spec.bound)
        if spec.kind == "number":
            return self.number(name, default, what=spec.what, check=spec.check)
        if spec.kind == "flag":
            return self.boolean(name, default)
        if spec.kind == "choice":
            return self.string(name, default, choices=spec.choices)
        if spec.kind == "vector":
            return self.vector(name, spec.n, default, what=spec.what)
        raise ValueError(f"{cls.__name__}.{name}: read by its table's parser, not declared")

    def fields(self, cls: type, skip: tuple[str, ...] = ()) -> dict[str, Any]:
        """The values of ``cls``'s declared keys (:func:`declared`), in field order, but
        those of kind ``"table"`` and those in ``skip``."""
        return {
            name: self.declared(cls, name)
            for name, f in _fields(cls).items()
            if KEY in f.metadata and f.metadata[KEY].kind != "table" and name not in skip
        }

    def tables(self, name: str) -> list[Any]:
        """The raw entries of an array of tables (``[[name]]``), or [] when absent."""
        value = self.data.get(name, [])
        if not isinstance(value, list):
            raise self.error(name, f"expected an array of tables ([[{name}]]), got {_show(value)}")
        return value


def _fields(cls: type) -> dict[str, dataclasses.Field[Any]]:
    return {f.name: f for f in dataclasses.fields(cls)}


def _vector(value: Any, n: int, source: str, key: str, what: str) -> tuple[Any, ...]:
    """``value`` as a tuple of ``n`` floats (typed for any length n), or a WorldFileError
    for ``key``."""
    if not isinstance(value, list | tuple) or len(value) != n:
        raise WorldFileError(source, key, f"expected {what}, got {_show(value)}")
    if not all(_is_number(v) for v in value):
        raise WorldFileError(source, key, f"expected {what}, got {_show(value)}")
    if any(abs(v) > bounds.MAX_EXTENT for v in value):
        raise WorldFileError(
            source,
            key,
            f"expected {what}, each within +-{bounds.MAX_EXTENT:g} m (a city), got {_show(value)}",
        )
    return tuple(float(v) for v in value)


def _is_number(value: Any) -> bool:
    """A finite int or float that fits a float (TOML booleans are not numbers)."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return False
    try:
        return math.isfinite(value)
    except OverflowError:
        return False
