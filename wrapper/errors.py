"""Typed exceptions of the coreshell tool.

Every error a user can cause derives from :class:`CoreShellError`; the CLI turns
each one into a single line on stderr and exit code 2.
"""

from __future__ import annotations


class CoreShellError(Exception):
    """Base class of every error caused by the user's input or data."""


class ParameterError(CoreShellError, ValueError):
    """A parameter is of the wrong type, out of range, unknown or inconsistent."""


class PackingError(CoreShellError, RuntimeError):
    """The force-biased packing could not remove all overlaps (density too high)."""


class DataError(CoreShellError, ValueError):
    """A file written by this tool (or by LAMMPS) is missing or corrupt."""
