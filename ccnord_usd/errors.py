"""Exceptions that the CLI maps onto exit codes.

:class:`InputError` -> exit 2 (bad input: missing, unreadable or malformed file,
refusing to overwrite); :class:`CheckFailed` -> exit 1 (a check ran and failed).
Messages are one line and name the file and the problem.
"""

from __future__ import annotations


class InputError(Exception):
    """Bad input from the user: exit code 2."""


class CheckFailed(Exception):
    """A verification ran and found differences: exit code 1."""
