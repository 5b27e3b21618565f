"""Load the ``lammps`` Python module of the PyPI wheel so that it finds MPICH.

The wheel ships ``libmpi.so.12`` in ``<venv>/lib`` but its ``liblammps.so`` has no RPATH
to it, so ``lammps.lammps()`` fails with ``OSError: libmpi.so.12``. Loading the library
globally before the first instance fixes that without ``LD_LIBRARY_PATH``.
"""

from __future__ import annotations

import ctypes
import os
import shutil
import sys
from functools import lru_cache
from pathlib import Path


@lru_cache(maxsize=1)
def _preload_mpi() -> None:
    for prefix in (sys.prefix, sys.base_prefix):
        lib = os.path.join(prefix, "lib", "libmpi.so.12")
        if os.path.exists(lib):
            ctypes.CDLL(lib, mode=ctypes.RTLD_GLOBAL)
            return


def lammps_module():
    """The imported ``lammps`` package, with MPI loaded."""
    _preload_mpi()
    import lammps

    return lammps


def new_lammps(log_file: str | os.PathLike):
    """A LAMMPS instance writing its log to ``log_file`` and nothing to the screen."""
    return lammps_module().lammps(cmdargs=["-screen", "none", "-log", str(log_file), "-nocite"])


def lmp_executable() -> str:
    """Path of the wheel's ``lmp`` executable (for rerunning kept decks and benchmarks)."""
    here = Path(sys.executable).parent / "lmp"
    if here.exists():
        return str(here)
    found = shutil.which("lmp")
    if found:
        return found
    return str(Path(lammps_module().__file__).parent / "lmp")


def mpiexec_executable() -> str:
    here = Path(sys.executable).parent / "mpiexec"
    if here.exists():
        return str(here)
    found = shutil.which("mpiexec")
    if not found:
        from wrapper.errors import ParameterError

        raise ParameterError("mpiexec not found (it comes with the lammps[mpi] wheel)")
    return found
