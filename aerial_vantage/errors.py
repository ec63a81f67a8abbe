"""User-facing errors: one clear message, exit code 2, no traceback."""

from __future__ import annotations


class UserError(Exception):
    """A mistake in the user's input (a world file, a CLI argument, a parameter).

    The CLI prints ``str(error)`` on one line and exits with :attr:`exit_code`.
    """

    exit_code = 2


class WorldFileError(UserError):
    """A world file that cannot be used: names the file, the key and what was expected."""

    def __init__(self, path: str, key: str | None, expected: str) -> None:
        self.path = str(path)
        self.key = key
        self.expected = expected
        where = f"{self.path}: {key}" if key else self.path
        super().__init__(f"{where}: {expected}")


class ParameterError(UserError):
    """A tracker parameter that a tracker rejects: :attr:`key` names it, so that a caller
    can say where it came from (a world file's ``tracker.KEY``, a ``--param``)."""

    def __init__(self, key: str, message: str) -> None:
        self.key = key
        super().__init__(message)
