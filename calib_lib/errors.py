"""Exception types for problems in a user's input: files and command-line arguments.

The ``calib`` command prints either as one line ``error: <message>`` and exits
with status 2; any other exception is a defect of the code (status 1).
"""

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

    def __reduce__(self):
        """Pickled as its file and message (a worker process's error reaches the caller)."""
        return type(self), (self.path, self.message)


class UsageError(ValueError):
    """A bad argument or option value: names it and says what is wrong.

    ``str(err)`` is the text the ``calib`` command prints after ``error:``, e.g.
    ``"--exports: only geometric and hybrid models have parameters"``.
    """
