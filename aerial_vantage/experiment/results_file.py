"""``DIR/results.csv``: the append-only table of a batch, one row per finished episode.

Each row is written, flushed and fsynced by the parent process as its episode finishes, and
ends with a :func:`row_check`, so that a row cut short by a crash is recognised and dropped
on opening (its episode runs again) and any other damage is a clear error; the file is never
overwritten. Cells are written by ``_cell`` and read back by :func:`parse_cell`. While a
batch runs it holds :func:`batch_lock` on its directory, so that it is the file's only writer.

Main names: :class:`ResultsFile`, :func:`parse_cell`, :func:`row_check`,
:data:`CHECK_COLUMN`, :func:`batch_lock`. The columns themselves are the row's
(:func:`~aerial_vantage.experiment.jobs.result_columns`).
"""

from __future__ import annotations

import contextlib
import csv
import json
import os
import sys
import zlib
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np

try:
    import fcntl
except ImportError:  # not POSIX: batches on one --out are not locked against each other
    fcntl = None  # type: ignore[assignment]

from aerial_vantage.errors import UserError
from aerial_vantage.experiment.layout import LOCK_NAME


def _cell(value: Any) -> str:
    """A CSV cell: lists as JSON, None as empty, floats exactly (repr)."""
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, list | tuple | dict):
        return json.dumps(value)
    if isinstance(value, float | np.floating):
        return repr(float(value))
    # One row is one line of the file (ResultsFile reads it line by line).
    return " ".join(str(value).splitlines())


def parse_cell(text: str) -> Any:
    """Inverse of :func:`_cell` for one cell: "" -> None, JSON lists, ints, floats, text."""
    if text == "":
        return None
    if text[0] in "[{":
        try:
            return json.loads(text)
        except json.JSONDecodeError:
            return text
    if text in ("true", "false"):
        return text == "true"
    for cast in (int, float):
        try:
            return cast(text)
        except ValueError:
            pass
    return text


CHECK_COLUMN = "row_check"
"""The last column of ``results.csv``: :func:`row_check` of the row's other cells, so that a
row cut short (even inside a number, with its newline kept) or edited is recognised."""


def row_check(cells: Sequence[str]) -> str:
    """CRC-32 (8 hex digits) of a row's cells as written, over whatever columns there are."""
    return f"{zlib.crc32(chr(31).join(cells).encode('utf-8')):08x}"


class ResultsFile:
    """``results.csv``: one row per finished episode, appended and fsynced one at a time.

    Every row ends with :data:`CHECK_COLUMN`. Opening the file reads the rows already there
    and checks the header (``columns`` + the check column). A last row cut short by a crash
    (no newline, or a cell cut inside with the newline kept: it fails its check) is dropped
    from the file with a notice on stderr, so that its episode runs again. Any other damage
    (bytes that are not UTF-8, a row that fails its check before the last, a bad key cell,
    a path that is not a readable file) is a UserError naming the file and the line: the
    file is never overwritten.

    Parameters
    ----------
    path : Path
        The CSV file (created with its header if missing or empty).
    columns : sequence of str
        The data columns (the check column is added after them).
    """

    def __init__(self, path: Path, columns: Sequence[str]) -> None:
        self.path = Path(path)
        self.columns = tuple(columns)
        self.header = (*self.columns, CHECK_COLUMN)
        self.rows: list[dict[str, Any]] = []
        self.dropped: list[int] = []
        """Line numbers of cut rows dropped on opening."""
        try:
            if self.path.is_dir():
                raise UserError(f"{self.path}: is a directory, expected the results file")
            if self.path.exists() and self.path.stat().st_size > 0:
                self._read_existing()
            else:
                with self.path.open("w", newline="", encoding="utf-8") as fh:
                    csv.writer(fh).writerow(self.header)
                    fh.flush()
                    os.fsync(fh.fileno())
        except OSError as err:
            raise UserError(
                f"{self.path}: cannot use the results file ({err.strerror or err})"
            ) from None

    def _damaged(self, line: int, what: str) -> UserError:
        return UserError(
            f"{self.path}: line {line}: {what}; the file is damaged or was edited: repair or "
            "delete that line, or use another --out"
        )

    def _read_existing(self) -> None:
        raw = self.path.read_bytes()
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError as err:
            raise self._damaged(raw[: err.start].count(b"\n") + 1, "not UTF-8 text") from None
        lines = text.split("\n")  # a row is one line: _cell keeps newlines out of cells
        if lines[-1] == "":
            lines.pop()
            cut = None
        else:
            cut = len(lines)  # killed in the middle of the last row: no newline
        header = tuple(next(csv.reader([lines[0]]), ()))
        if header != self.header:
            raise UserError(
                f"{self.path}: expected the results columns of this version "
                f"({', '.join(self.header[:4])}, ... {CHECK_COLUMN}), got "
                f"{', '.join(header[:4]) or 'an empty header'}; use another --out directory"
            )
        for number, line in enumerate(lines[1:], start=2):
            cells = next(csv.reader([line]), [])
            intact = len(cells) == len(self.header) and cells[-1] == row_check(cells[:-1])
            if number == len(lines) and (cut is not None or not intact):
                cut = number
                break
            if not intact:
                raise self._damaged(number, f"the row fails its {CHECK_COLUMN}")
            row = {k: parse_cell(v) for k, v in zip(self.columns, cells, strict=False)}
            if "seed" in row and not (isinstance(row["seed"], int) and row["seed"] >= 0):
                raise self._damaged(number, f"seed {cells[self.columns.index('seed')]!r}")
            self.rows.append(row)
        if cut is not None:
            keep = "".join(f"{line}\n" for line in lines[: cut - 1]).encode("utf-8")
            with self.path.open("r+b") as fh:
                fh.truncate(len(keep))
            self.dropped.append(cut)
            print(
                f"aerial-vantage: {self.path}: line {cut} was cut short (a batch stopped while "
                "writing it); dropped, its episode runs again",
                file=sys.stderr,
            )

    def latest(self) -> dict[tuple[str, str, int], dict[str, Any]]:
        """The last row of each (world, tracker, seed)."""
        out = {}
        for row in self.rows:
            out[(str(row["world"]), str(row["tracker"]), int(row["seed"]))] = row
        return out

    def append(self, row: dict[str, Any]) -> None:
        """Write one row and make it durable before returning (flush + fsync)."""
        cells = [_cell(row.get(c)) for c in self.columns]
        with self.path.open("a", newline="", encoding="utf-8") as fh:
            csv.writer(fh).writerow([*cells, row_check(cells)])
            fh.flush()
            os.fsync(fh.fileno())
        self.rows.append({c: parse_cell(v) for c, v in zip(self.columns, cells, strict=True)})


_LOCKS: dict[Path, list[Any]] = {}
"""Locks this process holds: resolved directory -> [open lock file, depth]."""


@contextlib.contextmanager
def batch_lock(out: Path) -> Iterator[None]:
    """Hold ``out/.batch.lock`` (an exclusive ``flock``, released by the system when this
    process ends, however it ends) while a batch runs, so that a second batch on the same
    directory refuses instead of running everything again. Re-entrant in one process.

    Raises
    ------
    UserError
        Another process holds the lock.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    key = out.resolve()
    if key in _LOCKS:
        _LOCKS[key][1] += 1
        try:
            yield
        finally:
            _LOCKS[key][1] -= 1
        return
    fh = (key / LOCK_NAME).open("a+", encoding="utf-8")
    try:
        if fcntl is not None:
            fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        fh.seek(0)
        holder = fh.read().strip() or "?"
        fh.close()
        raise UserError(
            f"--out {str(out)!r}: another batch (process {holder}) is running in this "
            "directory; wait for it to finish, or use another --out"
        ) from None
    fh.seek(0)
    fh.truncate()
    fh.write(f"{os.getpid()}\n")
    fh.flush()
    _LOCKS[key] = [fh, 1]
    try:
        yield
    finally:
        del _LOCKS[key]
        fh.close()  # releases the flock
