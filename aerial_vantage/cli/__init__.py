"""The ``aerial-vantage`` command line (the top layer: it imports the others, none imports it).

Only argument parsing, printing and exit codes live here; what the Python API also uses stays
in its layer (``aerial_vantage.experiment``, ``aerial_vantage.argtypes``). The parser and
:func:`main` are in :mod:`.app`, each group of sub-commands in a module of its own.
"""

from __future__ import annotations

from aerial_vantage.cli.app import build_parser, main

__all__ = ["build_parser", "main"]
