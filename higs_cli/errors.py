"""Errors that the shell turns into one-line messages and exit codes.

Exit codes are part of the interface:
0 success / certified, 1 a negative verdict or a failed check, 2 bad input or usage.
"""

from __future__ import annotations

EXIT_OK = 0
EXIT_NEGATIVE = 1
EXIT_BAD_INPUT = 2


def one_line(text: str) -> str:
    """Escape line breaks and other control characters: an error message stays one line."""
    return "".join(ch if ch.isprintable() or ch == " " else repr(ch)[1:-1] for ch in str(text))


class HigsError(ValueError):
    """Base class of every error higs raises on purpose (a ``ValueError``).

    Messages name the file, the field or the function argument, never a command-line option;
    the CLI (:mod:`higs_cli.cli`) translates argument names to the options a user typed.
    """

    exit_code = EXIT_NEGATIVE


class InputError(HigsError):
    """A file, field, shape or value is wrong.

    Parameters
    ----------
    source : str
        The file (or ``"argument"`` for a function argument) the bad value came from.
    field : str
        Dotted path of the offending field, e.g. ``state_space.A[2]``.
    expected : str
        What was expected, in plain words (and, when useful, what was found).

    Examples
    --------
    >>> from higs_cli import InputError
    >>> err = InputError("plant.yaml", "state_space.B", "expected 4 rows (one per state), got 3")
    >>> print(err)
    plant.yaml: state_space.B: expected 4 rows (one per state), got 3
    >>> err.exit_code, isinstance(err, ValueError)
    (2, True)
    """

    exit_code = EXIT_BAD_INPUT

    def __init__(self, source: str, field: str, expected: str):
        self.source = one_line(source)
        self.field = one_line(field)
        self.expected = one_line(expected)
        where = f"{self.source}: {self.field}: " if field else f"{self.source}: "
        super().__init__(where + self.expected)

    def __reduce__(self):  # picklable across worker processes despite the custom signature
        return (type(self), (self.source, self.field, self.expected))


class NegativeResult(HigsError):
    """A check failed or a request cannot be met (exit code 1)."""

    exit_code = EXIT_NEGATIVE


class ArgumentError(InputError):
    """A function argument or option has a bad value (exit code 2).

    The message names the argument as the Python API spells it (``omega_h``, ``engine``); the CLI
    shell replaces it by the option that set it (``--omega-h``) when the user typed one.

    Parameters
    ----------
    argument : str
        The argument's name, e.g. ``omega_h``.
    expected : str
        What was expected, in plain words (and, when useful, what was found).

    Examples
    --------
    >>> import higs_cli
    >>> try:
    ...     higs_cli.describing_function(k_h=-1.0, omega_h=100.0, omega=[10.0])
    ... except higs_cli.ArgumentError as err:
    ...     print(err.argument, "|", err)
    k_h | argument k_h: ...
    """

    def __init__(self, argument: str, expected: str):
        self.source = "argument"
        self.argument = self.field = one_line(argument)
        self.expected = one_line(expected)
        HigsError.__init__(self, f"argument {self.argument}: {self.expected}")

    def __reduce__(self):
        return (type(self), (self.argument, self.expected))
