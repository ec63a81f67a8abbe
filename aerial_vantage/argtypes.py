"""Argument checks shared by the command-line sub-commands (one message per mistake)."""

from __future__ import annotations

import argparse
import math
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import overload

from aerial_vantage import bounds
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


def int_in(lo: int, hi: int, reason: str = "") -> Callable[[str], int]:
    """argparse type: an integer in [lo, hi] (the message gives the range and ``reason``)."""
    what = f"an integer in [{lo:,}, {hi:,}]" + (f" ({reason})" if reason else "")

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
        if not lo <= value <= hi:
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}")
        return value

    parse.__name__ = "integer"  # argparse names the type in its own messages
    return parse


steps_arg = int_in(1, bounds.MAX_STEPS, "control steps")
"""argparse type of ``--steps``."""
seed_arg = int_in(0, bounds.MAX_SEED, "a 64-bit seed")
"""argparse type of ``--seed`` and ``--generator-seed``."""


def finite_float(text: str) -> float:
    """argparse type: a finite number (no nan, no inf)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def coordinate(text: str) -> float:
    """argparse type: a finite coordinate within the world extent (m)."""
    value = finite_float(text)
    if abs(value) > bounds.MAX_EXTENT:
        raise argparse.ArgumentTypeError(
            f"expected a coordinate within +-{bounds.MAX_EXTENT:g} m, got {text!r}"
        )
    return value


def timeout_arg(text: str) -> float:
    """argparse type of ``--episode-timeout``: seconds in (0, 1 day]."""
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not 0 < value <= 86400:
        raise argparse.ArgumentTypeError(f"expected seconds in (0, 86400], got {text!r}")
    return value


def probe_directory(directory: Path, option: str) -> None:
    """Create and delete a file in ``directory``, so that an unwritable place is a
    UserError before a long run rather than a traceback after it."""
    try:
        fd, name = tempfile.mkstemp(prefix=".probe-", dir=directory)
    except OSError as err:
        raise UserError(
            f"{option}: cannot write in {str(directory)!r} ({err.strerror or err})"
        ) from None
    os.close(fd)
    os.unlink(name)


@overload
def output_path(text: str, option: str, suffixes: tuple[str, ...]) -> Path: ...
@overload
def output_path(text: None, option: str, suffixes: tuple[str, ...]) -> None: ...
@overload
def output_path(text: str | None, option: str, suffixes: tuple[str, ...]) -> Path | None: ...


def output_path(text: str | None, option: str, suffixes: tuple[str, ...]) -> Path | None:
    """An output file path checked before a long run, so nothing is lost at its end: the
    suffix is one of ``suffixes``, the directory exists and a file can be written in it, and
    an existing file is writable. None stays None."""
    if text is None:
        return None
    if "\0" in str(text):
        raise UserError(f"{option}: expected a file path, got {str(text)!r} (a NUL character)")
    path = Path(text)
    if path.suffix.lower() not in suffixes:
        raise UserError(
            f"{option}: expected a path ending in {' or '.join(suffixes)}, got {str(text)!r}"
        )
    try:
        if not path.parent.is_dir():
            raise UserError(f"{option}: directory {str(path.parent)!r} does not exist")
        if path.is_dir():
            raise UserError(f"{option}: {str(text)!r} is a directory, expected a file path")
        probe_directory(path.parent, option)
        if path.exists() and not os.access(path, os.W_OK):
            raise UserError(f"{option}: {str(text)!r} exists and is not writable")
    except OSError as err:  # a name too long, a loop of symbolic links, ...
        raise UserError(f"{option}: cannot use {str(text)!r} ({err.strerror or err})") from None
    return path


def _out_dir(text: str) -> Path:
    """``--out``: an existing directory, or one to create (with its missing parents, as
    ``mkdir -p`` does, when the run writes its first file); either way the nearest directory
    that exists is probed for writing now (a file is created and deleted) rather than at the
    end."""
    if "\0" in text:
        raise UserError(f"--out: expected a directory path, got {text!r} (a NUL character)")
    out = Path(text)
    try:
        if out.exists() and not out.is_dir():
            raise UserError(f"--out: {text!r} exists and is not a directory")
        existing = next((p for p in (out, *out.parents) if p.exists()), Path("."))
        if not existing.is_dir():
            raise UserError(
                f"--out: cannot create {text!r}: {str(existing)!r} exists and is not a directory"
            )
        probe_directory(existing, "--out")
    except OSError as err:
        raise UserError(f"--out: cannot use {text!r} ({err.strerror or err})") from None
    return out
