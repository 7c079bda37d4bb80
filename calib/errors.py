"""Exceptions that calib raises for problems the user can fix.

Anything derived from :class:`CalibError` is reported by the command line as
one clear message on stderr with exit status 2, never as a traceback.
"""

from __future__ import annotations


class CalibError(Exception):
    """A problem with the user's input or request (exit status 2 on the command line)."""


class InputError(CalibError, ValueError):
    """A bad value given by the user (an option, a parameter, a pipeline key)."""


class DataError(CalibError, ValueError):
    """A data file that cannot be read; ``problems`` lists every fault found.

    Parameters
    ----------
    path : str
        The file at fault.
    problems : list of str
        One message per problem, each already naming line and column where one
        row is at fault.
    """

    def __init__(self, path: str, problems: list[str]):
        self.path = str(path)
        self.problems = list(problems)
        shown = "\n".join(f"  - {p}" for p in self.problems)
        super().__init__(f"{self.path}: cannot be read:\n{shown}")


class CalibWarning(UserWarning):
    """Something a user should know about a result (a default relied on, a failed check)."""


class LawDefinitionError(CalibError, TypeError):
    """A friction-law class that misses a required part (raised when it is defined)."""


class LikelihoodNaNError(FloatingPointError):
    """The log-likelihood returned NaN (or +inf): a bug in the likelihood, not in the data.

    An impossible parameter or a failed solve must return ``-inf``.
    """
