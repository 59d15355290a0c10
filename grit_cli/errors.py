"""User-facing errors: one sentence, an exit code, no traceback."""

from __future__ import annotations

EXIT_OK = 0
EXIT_FAILURE = 1  # the work itself failed
EXIT_USAGE = 2  # bad usage or bad input


class GritError(Exception):
    """An error the user can fix; `message` is one sentence that names the file and the fix."""

    def __init__(self, message: str, exit_code: int = EXIT_USAGE):
        super().__init__(message)
        self.message = message
        self.exit_code = exit_code


class WorkFailed(GritError):
    """The inputs were fine but the work failed (exit code 1)."""

    def __init__(self, message: str):
        super().__init__(message, exit_code=EXIT_FAILURE)
