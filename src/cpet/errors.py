"""The exceptions cpet raises."""

from __future__ import annotations


class ProblemError(ValueError):
    """Bad problem data, found at construction.  The message names the field and the fix."""


class SolveError(RuntimeError):
    """Raised by ``solve(..., throw=True)`` when a solve fails; carries the Solution."""

    def __init__(self, message: str, solution=None):
        super().__init__(message)
        self.solution = solution


class SolutionFileError(ValueError):
    """A solution file that cannot be read: damaged, truncated or of another version."""
