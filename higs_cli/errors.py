"""Errors that the shell turns into one-line messages and exit codes.

Exit codes are part of the interface:
0 success / certified, 1 a negative verdict or a failed check, 2 bad input or usage.
"""

from __future__ import annotations

EXIT_OK = 0
EXIT_NEGATIVE = 1
EXIT_BAD_INPUT = 2


class HigsError(Exception):
    """Base class of all errors the CLI reports as one line."""

    exit_code = EXIT_NEGATIVE


class InputError(HigsError):
    """A file, field, shape or value is wrong.

    Parameters
    ----------
    source : str
        The file (or "command line") the bad value came from.
    field : str
        Dotted path of the offending field, e.g. ``state_space.A[2]``.
    expected : str
        What was expected, in plain words (and, when useful, what was found).
    """

    exit_code = EXIT_BAD_INPUT

    def __init__(self, source: str, field: str, expected: str):
        self.source = str(source)
        self.field = field
        self.expected = expected
        where = f"{self.source}: {field}: " if field else f"{self.source}: "
        super().__init__(where + expected)


class NegativeResult(HigsError):
    """A check failed or a request cannot be met (exit code 1)."""

    exit_code = EXIT_NEGATIVE
