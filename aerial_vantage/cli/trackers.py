"""The ``trackers`` sub-command: every tracker (built-in and installed) with each of its
parameters' default, unit and meaning.

Main names: :func:`register`, :func:`cmd_trackers`, :func:`describe_trackers` (its lines).
"""

from __future__ import annotations

import argparse
from typing import Any

from aerial_vantage.experiment.parameters import show_value


def _show_default(value: Any) -> str:
    if isinstance(value, float):
        text = f"{value:.6g}"
        return text + ".0" if text.lstrip("-").isdigit() else text
    if isinstance(value, str):
        return f'"{value}"'
    return show_value(value)


def describe_trackers() -> list[str]:
    """The lines of ``aerial-vantage trackers``: every tracker, then each of its parameters
    with its default, unit and meaning."""
    from aerial_vantage.tracking.params import first_sentence, tracker_parameters
    from aerial_vantage.tracking.registry import TRACKERS, available_trackers, tracker_class

    lines = []
    for name, target in sorted(available_trackers().items()):
        cls = tracker_class(name)
        kind = "planar" if getattr(cls, "planar", False) else "3-D"
        origin = "" if name in TRACKERS else ", installed"
        summary = first_sentence(" ".join((cls.__doc__ or "").split("\n\n")[0].split()))
        lines.append(f"{name} ({kind}{origin}: {target})" + (f": {summary}" if summary else ""))
        params = tracker_parameters(cls)
        if not params:
            lines.append("    (no parameter dataclass: the class checks its own parameters)")
        for p in params:
            lines.append(
                f"    {p.name:<18} {_show_default(p.default):>10}  {p.unit or '-':<6} {p.meaning}"
            )
    return lines


def cmd_trackers(args: argparse.Namespace) -> int:
    for line in describe_trackers():
        print(line)
    return 0


def register(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add the ``trackers`` sub-command."""
    p = subparsers.add_parser(
        "trackers",
        help="list the trackers and their parameters",
        description="List every tracker (built-in and installed through the "
        "aerial_vantage.trackers entry points) with each parameter's default, unit and "
        "meaning. Set them with --param TRACKER.KEY=VALUE, --sweep TRACKER.KEY=V1,V2 (batch) "
        "or a world file's [tracker.params.TRACKER] table.",
    )
    p.set_defaults(func=cmd_trackers)
    return p
