"""Argument checks shared by the command-line sub-commands (one message per mistake)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import overload

from aerial_vantage.errors import UserError


def positive_int(text: str) -> int:
    """argparse type: an integer > 0."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if value <= 0:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
    return value


def nonneg_int(text: str) -> int:
    """argparse type: an integer >= 0."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0, got {text!r}")
    return value


@overload
def output_path(text: str, option: str, suffixes: tuple[str, ...]) -> Path: ...
@overload
def output_path(text: None, option: str, suffixes: tuple[str, ...]) -> None: ...
@overload
def output_path(text: str | None, option: str, suffixes: tuple[str, ...]) -> Path | None: ...


def output_path(text: str | None, option: str, suffixes: tuple[str, ...]) -> Path | None:
    """An output file path checked before a long run, so nothing is lost at its end: the
    suffix is one of ``suffixes`` and the directory exists. None stays None."""
    if text is None:
        return None
    path = Path(text)
    if path.suffix.lower() not in suffixes:
        raise UserError(
            f"{option}: expected a path ending in {' or '.join(suffixes)}, got {str(text)!r}"
        )
    if not path.parent.exists():
        raise UserError(f"{option}: directory {str(path.parent)!r} does not exist")
    if path.is_dir():
        raise UserError(f"{option}: {str(text)!r} is a directory, expected a file path")
    return path
