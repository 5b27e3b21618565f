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


class RunTimeout(CoreShellError, RuntimeError):
    """A run took longer than its wall-time limit (``study run --run-timeout``)."""


class Interrupted(KeyboardInterrupt):
    """A signal (SIGINT, SIGTERM, SIGHUP) asked the process to stop.

    A KeyboardInterrupt, so that no ``except Exception`` records it as a failed run and
    code that handles Ctrl-C handles SIGTERM (what SLURM sends at a job's wall-time
    limit) alike. ``signum`` is the signal; ``exit_code`` the shell's code for it (130
    for SIGINT, 143 for SIGTERM); the message says what was kept.
    """

    def __init__(self, signum: int, message: str | None = None) -> None:
        import signal

        self.signum = int(signum)
        self.signal_name = signal.Signals(self.signum).name
        super().__init__(message or f"interrupted by {self.signal_name}")

    @property
    def exit_code(self) -> int:
        return 128 + self.signum
