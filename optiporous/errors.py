"""Exceptions of optiporous.

``OptiporousError`` and its subclasses are *user-facing*: they describe bad input or an
unreachable request, and the command line prints their message (no traceback) and exits
with code 2.  Anything else that escapes is an internal error (exit code 1).
"""

from __future__ import annotations


class OptiporousError(Exception):
    """Bad input or an unreachable request; the CLI prints the message and exits with 2."""


class ConfigError(OptiporousError):
    """One or more problems in a configuration file.

    Parameters
    ----------
    problems
        Every problem found, each already formatted as
        ``"<file>:<line>: <dotted.key>: <rule>, but got <value>"``.
    """

    def __init__(self, problems: list[str]):
        self.problems = list(problems)
        n = len(self.problems)
        head = f"{n} problem{'s' if n != 1 else ''} in the configuration:"
        super().__init__("\n".join([head, *("  " + p for p in self.problems)]))


class JammingError(OptiporousError):
    """The packing jammed before the target packing fraction was reached."""

    def __init__(self, message: str, reached: float, target: float):
        self.reached = reached
        self.target = target
        super().__init__(message)
