"""The compiled MUSEN models (``wrapper/run/lammps/plugin/``): build once, load from every deck.

The C++ sources in ``wrapper/run/lammps/plugin`` (see its README.md) are compiled against the
headers the ``lammps`` wheel ships into one shared library, ``musen_plugin.so``, that
LAMMPS's ``plugin load`` reads. It is built at first use into a cache folder keyed by the
sources, the LAMMPS version, the compiler and its flags, so a changed source or a new
wheel builds again and everything else reuses the library. The cache is
``$CORESHELL_PLUGIN_CACHE``, else ``$XDG_CACHE_HOME/coreshell/plugins``, else
``~/.cache/coreshell/plugins``. A build goes to a temporary file first and is renamed
into place, so processes that build at the same time (a campaign's first runs) cannot
load a half-written library.

Each run folder gets its own copy of the library as ``musen_plugin.so`` (150 kB; not a
hard link: a file copied over one run folder's library would otherwise rewrite the cached
one and every other folder's in place, and crash the runs that have it loaded with
SIGBUS) and its deck loads it with
``plugin load ./musen_plugin.so``: ``lmp -in in.compress`` in that folder runs the same
simulation as the driver, also after the folder has been moved or the cache cleared.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
from functools import lru_cache
from pathlib import Path

from wrapper.errors import CoreShellError

SOURCE_DIR = Path(__file__).resolve().parent / "plugin"
#: The library's name in a run folder (the deck loads ``./`` + this).
PLUGIN_NAME = "musen_plugin.so"
FLAGS = ("-O3", "-fno-math-errno", "-ffp-contract=off", "-std=c++17", "-shared", "-fPIC", "-s", "-DLAMMPS_SMALLBIG")


class PluginBuildError(CoreShellError, RuntimeError):
    """The compiled MUSEN models could not be built (no compiler, or a failed build)."""


def sources() -> list[Path]:
    """The plugin's C++ sources and headers, in a fixed order."""
    return sorted(p for p in SOURCE_DIR.iterdir() if p.suffix in (".cpp", ".h"))


def _lammps_package() -> Path:
    from wrapper.run.lammps.loader import lammps_module

    return Path(lammps_module().__file__).resolve().parent


def include_dirs() -> list[Path]:
    """The wheel's LAMMPS headers and MPICH's ``mpi.h`` (which ``pointers.h`` includes)."""
    lammps_inc = _lammps_package() / "include" / "lammps"
    if not (lammps_inc / "bond.h").is_file():
        raise PluginBuildError(f"the lammps package has no C++ headers in {lammps_inc}; "
                               "install the pinned wheel (pip install -e .) to build the MUSEN models")
    dirs = [lammps_inc]
    for prefix in (sys.prefix, sys.base_prefix):
        if (Path(prefix) / "include" / "mpi.h").is_file():
            dirs.append(Path(prefix) / "include")
            break
    else:
        raise PluginBuildError(f"mpi.h not found in {sys.prefix}/include (it comes with the lammps[mpi] wheel)")
    return dirs


def compiler() -> str:
    """The C++ compiler: ``$CXX``, else g++, else c++ or clang++."""
    for name in ([os.environ["CXX"]] if os.environ.get("CXX") else []) + ["g++", "c++", "clang++"]:
        found = shutil.which(name)
        if found:
            return found
    raise PluginBuildError("the compiled MUSEN models need a C++17 compiler and none was found: "
                           "install g++ (Debian/Ubuntu: apt-get install g++; conda: gxx) or set CXX; "
                           "the LAMMPS-native profile (--profile lammps) needs none")


@lru_cache(maxsize=None)
def _compiler_identity(cxx: str) -> str:
    try:
        out = subprocess.run([cxx, "--version"], capture_output=True, text=True, timeout=60)
    except (OSError, subprocess.SubprocessError) as exc:
        raise PluginBuildError(f"the C++ compiler {cxx} does not run: {exc}") from None
    return out.stdout.splitlines()[0] if out.stdout else cxx


def cache_dir() -> Path:
    if os.environ.get("CORESHELL_PLUGIN_CACHE"):
        return Path(os.environ["CORESHELL_PLUGIN_CACHE"])
    base = Path(os.environ["XDG_CACHE_HOME"]) if os.environ.get("XDG_CACHE_HOME") else Path.home() / ".cache"
    return base / "coreshell" / "plugins"


def build_key(cxx: str) -> str:
    """What the library depends on: sources, LAMMPS version and headers, compiler, flags."""
    h = hashlib.sha256()
    for path in sources():
        h.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    from wrapper.run.lammps.loader import lammps_module

    h.update(str(getattr(lammps_module(), "__version__", "")).encode() + b"\0")
    h.update((include_dirs()[0] / "lammps.h").read_bytes())
    h.update(_compiler_identity(cxx).encode() + b"\0" + " ".join(FLAGS).encode())
    return h.hexdigest()[:20]


@lru_cache(maxsize=1)
def plugin_library() -> Path:
    """The built library (built now if the cache does not hold this version)."""
    cxx = compiler()
    target = cache_dir() / build_key(cxx) / PLUGIN_NAME
    if target.is_file():
        return target
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=".build-", suffix=".so", dir=target.parent)
    os.close(fd)
    units = [str(p) for p in sources() if p.suffix == ".cpp"]
    cmd = [cxx, *FLAGS, *(f"-I{d}" for d in include_dirs()), *units, "-o", tmp]
    try:
        out = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
        if out.returncode != 0:
            tail = " | ".join(out.stderr.strip().splitlines()[-3:])
            raise PluginBuildError(f"building the MUSEN plugin failed ({cxx}): {tail}")
        os.replace(tmp, target)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return target


def install_plugin(folder: Path) -> Path:
    """Put a copy of the library into a run folder as ``musen_plugin.so`` (its own inode)."""
    source = plugin_library()
    dest = Path(folder) / PLUGIN_NAME
    tmp = dest.with_name(f".{PLUGIN_NAME}.tmp")
    if tmp.exists():
        tmp.unlink()
    shutil.copyfile(source, tmp)
    os.chmod(tmp, 0o755)
    os.replace(tmp, dest)
    return dest
