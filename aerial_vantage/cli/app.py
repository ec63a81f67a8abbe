"""The ``aerial-vantage`` command line: parse, dispatch, report. Nothing more.

User mistakes (a bad world file, an unknown tracker, a bad argument) print one line naming
what was wrong and exit with status 2, without a traceback.

Each group of sub-commands lives in its own module of this package and adds its parsers with
a ``register`` function: :mod:`.episode` (run, inspect, view), :mod:`.worlds` (export,
worlds, generate), :mod:`.trackers`, :mod:`.batch`, :mod:`.suite` (suite, suites) and
:mod:`.bench`. They import the heavy layers (MuJoCo, perception, rerun) inside their command
functions, so that building the parser stays light.
"""

from __future__ import annotations

import argparse
import os
import sys

from aerial_vantage import __version__
from aerial_vantage.cli import batch, bench, episode, suite, trackers, worlds
from aerial_vantage.errors import UserError


class OneLineParser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line (the project's rule for bad input):
    ``aerial-vantage run: error: argument --steps: ...; see aerial-vantage run --help``.
    Sub-command parsers are of the same class (``add_subparsers`` uses ``type(self)``)."""

    def error(self, message: str):  # noqa: D102 - argparse's hook
        message = " ".join(message.split())
        self.exit(2, f"{self.prog}: error: {message}; see {self.prog} --help\n")


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog="aerial-vantage",
        description="Map-free, visibility-based aerial target tracking in MuJoCo cities.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True

    episode.register(sub)
    worlds.register(sub)
    trackers.register(sub)
    batch.register(sub)
    suite.register(sub)
    worlds.register_generate(sub)
    bench.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``aerial-vantage`` console script."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as stop:  # --help, --version (0) or a bad argument (2, one line)
        return stop.code if isinstance(stop.code, int) else 2
    try:
        return int(args.func(args) or 0)
    except UserError as err:
        print(f"aerial-vantage: error: {err}", file=sys.stderr)
        return err.exit_code
    except KeyboardInterrupt:
        print("aerial-vantage: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # The reader of stdout went away (`aerial-vantage trackers | head`): stop quietly, as
        # a Unix filter does. stdout is pointed at /dev/null so that the interpreter's own
        # flush at exit cannot raise again (Python's documentation, "Note on SIGPIPE").
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 141  # 128 + SIGPIPE, the shell's status for a filter stopped this way


if __name__ == "__main__":
    raise SystemExit(main())
