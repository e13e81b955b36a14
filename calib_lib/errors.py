"""The one exception type for problems in a user's input files."""

from pathlib import Path


class DatasetError(ValueError):
    """A user-input problem: names the file and says what is wrong.

    ``str(err)`` reads ``<file>: <what is wrong>``, the line the ``calib``
    command prints after ``error:``. Row and column, where known, belong in
    the message (``"row 12, column 'q3': not a number"``).
    """

    def __init__(self, path: str | Path | None, message: str):
        self.path = None if path is None else Path(path)
        self.message = message
        super().__init__(f"{self.path if path is not None else '<input>'}: {message}")


class UsageError(ValueError):
    """A problem with a command's arguments or a run setting; ``str(err)`` says what."""
