"""``aerial-vantage view PATH.rrd``: open a recording in the rerun viewer.

The viewer is the ``rerun`` command that ships with ``rerun-sdk`` (the same version that
wrote the file). Without it, or without a display, the command says how to view the file
instead. The recording's default blueprint lays the viewer out.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

from aerial_vantage.errors import UserError

INSTALL_HINT = "pip install 'rerun-sdk>=0.41,<0.42' (it provides the `rerun` command)"


def viewer_command(path: Path, exe: str) -> list[str]:
    """The command line that opens ``path`` in the viewer ``exe``."""
    return [exe, str(path)]


def has_display(environ: dict[str, str] | None = None, platform: str | None = None) -> bool:
    """True unless this is Linux without an X11 or Wayland display."""
    env = os.environ if environ is None else environ
    plat = sys.platform if platform is None else platform
    if not plat.startswith("linux"):
        return True
    return bool(env.get("DISPLAY") or env.get("WAYLAND_DISPLAY"))


def view_recording(
    path: str | Path,
    *,
    launch: Callable[[Sequence[str]], int] = subprocess.call,
    which: Callable[[str], str | None] = shutil.which,
    display: bool | None = None,
) -> int:
    """Open ``path`` in the rerun viewer and wait for it to close; return its exit status.

    Parameters
    ----------
    path : str or Path
        An existing ``.rrd`` file.
    launch : callable
        Runs the viewer's command line (tests pass a fake).
    which : callable
        Finds the ``rerun`` executable (tests pass a fake).
    display : bool, optional
        Whether a display is available (default: :func:`has_display`).

    Raises
    ------
    UserError
        A missing or non-``.rrd`` file, no viewer installed, or no display; the message
        says what to do.
    """
    p = Path(path)
    if not p.is_file():
        raise UserError(f"view: recording {str(path)!r} does not exist")
    if p.suffix.lower() != ".rrd":
        raise UserError(f"view: expected a rerun recording ending in .rrd, got {str(path)!r}")
    exe = which("rerun")
    if exe is None:
        raise UserError(
            f"view: the rerun viewer is not installed; {INSTALL_HINT}, then run `rerun {p}`"
        )
    if not (has_display() if display is None else display):
        raise UserError(
            f"view: no display here; copy {p} to a machine with one and run `rerun {p}`, "
            f"or serve it to a browser with `rerun --web-viewer {p}`"
        )
    return int(launch(viewer_command(p, exe)))


def print_recording_info(path: str | Path, out: Callable[[str], None] = print) -> int:
    """Print the recording properties of ``path`` (:mod:`.properties`): what it recorded.

    Raises
    ------
    UserError
        A missing or non-``.rrd`` file, or one rerun cannot read.
    """
    from aerial_vantage.recording.properties import describe_properties, read_properties

    p = Path(path)
    if not p.is_file():
        raise UserError(f"view: recording {str(path)!r} does not exist")
    if p.suffix.lower() != ".rrd":
        raise UserError(f"view: expected a rerun recording ending in .rrd, got {str(path)!r}")
    try:
        props = read_properties(p)
    except Exception as err:  # noqa: BLE001 - rerun's reader raises several kinds
        raise UserError(f"view: cannot read {str(path)!r} as a rerun recording ({err})") from None
    for line in describe_properties(props):
        out(line)
    return 0
