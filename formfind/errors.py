"""Typed errors and warnings of formfind.

Every error raised for bad input is a :class:`FormfindInputError` (a ``ValueError``) whose message names the
offending vertex, face, edge, field or option and says how to fix it. The command line turns these into a
one-line message on stderr and exit code 2 (see CONTRACT.md).
"""
from __future__ import annotations

__all__ = [
    "FormfindInputError",
    "MeshError",
    "SupportError",
    "LoadError",
    "OptionError",
    "FileFormatError",
    "SpecError",
    "NumericalBreakdown",
    "FormfindWarning",
]


class FormfindInputError(ValueError):
    """Base class of every bad-input error (exit code 2 on the command line)."""


class MeshError(FormfindInputError):
    """The mesh is not valid: bad coordinates, indices, faces, edges or topology."""


class SupportError(FormfindInputError):
    """The supports / fixed vertices are missing, unknown or leave the system singular."""


class LoadError(FormfindInputError):
    """Loads, thickness or unit weight are negative, non-finite, or the total load is zero."""


class OptionError(FormfindInputError):
    """An unknown option name or an option value out of range."""


class FileFormatError(FormfindInputError):
    """A file could not be read: it names the file and, where known, the line."""

    def __init__(self, path, message, line=None):
        where = f"{path}" if line is None else f"{path}:{line}"
        super().__init__(f"{where}: {message}")
        self.path = str(path)
        self.line = line


class SpecError(FormfindInputError):
    """A structure or sweep spec has a missing or mistyped field."""


class NumericalBreakdown(RuntimeError):
    """A solve broke down numerically (singular factorisation, NaN); carries the iteration."""

    def __init__(self, message, iteration=None):
        super().__init__(message if iteration is None else f"iteration {iteration}: {message}")
        self.iteration = iteration


class FormfindWarning(UserWarning):
    """A warning that a run goes on with (recorded in result.json and report.html)."""
