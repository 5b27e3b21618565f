"""The compiled MUSEN models (``wrapper/run/lammps/plugin/``): build once, load from every deck.

The C++ sources in ``wrapper/run/lammps/plugin`` (see its README.md) are compiled against the
headers the ``lammps`` wheel ships into one shared library, ``musen_plugin.so``, that
LAMMPS's ``plugin load`` reads. It is built at first use into a cache folder keyed by the
sources, the LAMMPS version, the compiler and its flags, so a changed source or a new
wheel builds again and everything else reuses the library. The cache is
``$CORESHELL_PLUGIN_CACHE``, else ``$XDG_CACHE_HOME/coreshell/plugins``, else
``~/.cache/coreshell/plugins``.

The cache trusts nothing it has not checked. A build writes the library to a temporary
file, renames it into place and then records its size and SHA-256 in a manifest beside
it (``musen_plugin.json``); a library is used only if it matches its manifest, else it is
built again (a truncated library would kill every run with SIGBUS, an empty one makes
LAMMPS report an unknown bond style). Builds take a lock (``.build.lock`` in the key
folder), so processes that start at the same time (a campaign's first runs) compile once;
the lock also records the compiler's process group, so a build killed half-way leaves
nothing running that the next builder does not stop, and its temporary files are removed.

Each run folder gets its own copy of the library as ``musen_plugin.so`` (150 kB; not a
hard link: a file copied over one run folder's library would otherwise rewrite the cached
one and every other folder's in place, and crash the runs that have it loaded with
SIGBUS), checked against the manifest after copying, and its deck loads it with
``plugin load ./musen_plugin.so``: ``lmp -in in.compress`` in that folder runs the same
simulation as the driver, also after the folder has been moved or the cache cleared.
"""

from __future__ import annotations

import fcntl
import hashlib
import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from functools import lru_cache
from pathlib import Path

from wrapper.errors import CoreShellError

SOURCE_DIR = Path(__file__).resolve().parent / "plugin"
#: The library's name in a run folder (the deck loads ``./`` + this).
PLUGIN_NAME = "musen_plugin.so"
#: The library's size and SHA-256, beside it in the key folder, written after it is in place.
MANIFEST_NAME = "musen_plugin.json"
#: The file a builder holds an exclusive flock on while it builds; it holds the compiler's
#: process group (``pgid host pid-namespace``) while the compiler runs.
LOCK_NAME = ".build.lock"
#: Every temporary file of a build starts with this: those present when a builder gets the
#: lock are a killed builder's leftovers.
TEMP_PREFIX = ".build-"
FLAGS = ("-O3", "-fno-math-errno", "-ffp-contract=off", "-std=c++17", "-shared", "-fPIC", "-s", "-DLAMMPS_SMALLBIG")
#: Seconds a build may take before it is stopped.
COMPILE_TIMEOUT = 600
# Set explicitly (not from the umask): a cache shared by a group must be readable by all.
LIBRARY_MODE = 0o755
MANIFEST_MODE = 0o644
FOLDER_BITS = 0o755  # added to a key folder's mode (group write or setgid set by its owner stay)
LOCK_MODE = 0o664    # a group sharing the cache must be able to take the lock

# Processes of a compile (the driver and the stages it runs). A process group recorded by a
# killed builder is killed only if every live process in it has one of these names: a
# recycled group id of some other program is left alone.
_COMPILER_STAGE = re.compile(
    r"^([\w.+-]*-)?(g\+\+|c\+\+|gcc|cc|clang|clang\+\+|cc1|cc1plus|lto1|lto-wrapper|collect2"
    r"|as|ld|ld\.bfd|ld\.gold|ld\.lld|lld|mold)(-[\d.]+)?$")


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


# --- verification --------------------------------------------------------------------------

def _digest(path: Path | str) -> tuple[int, str]:
    """Size and SHA-256 of a file (about 0.5 ms for the 150 kB library)."""
    h = hashlib.sha256()
    size = 0
    with open(path, "rb") as f:
        while chunk := f.read(1 << 20):
            h.update(chunk)
            size += len(chunk)
    return size, h.hexdigest()


def read_manifest(folder: Path) -> dict | None:
    """The manifest of the library in a key folder, or None if it is missing or unreadable."""
    try:
        data = json.loads((Path(folder) / MANIFEST_NAME).read_text())
    except (OSError, ValueError):
        return None
    if not (isinstance(data, dict) and isinstance(data.get("size"), int) and isinstance(data.get("sha256"), str)):
        return None
    return data


def _mismatch(size: int, sha: str, manifest: dict) -> str | None:
    if size != manifest["size"]:
        return f"size {size}, expected {manifest['size']}"
    if sha != manifest["sha256"]:
        return f"SHA-256 {sha[:16]}..., expected {manifest['sha256'][:16]}..."
    return None


def _damage(target: Path) -> str | None:
    """None if ``target`` is the library its manifest records, else what is wrong with it:
    "" when there is no library yet (a first build, nothing to report), else a phrase for
    the one line that says why it is rebuilt."""
    try:
        size, sha = _digest(target)
    except FileNotFoundError:
        return ""
    except OSError as exc:
        return f"could not be read ({exc.strerror})"
    manifest = read_manifest(target.parent)
    if manifest is None:
        # Caches made before manifests existed cannot be told from damaged ones.
        return f"has no manifest {MANIFEST_NAME} (made by an older version, or damaged)"
    wrong = _mismatch(size, sha, manifest)
    return None if wrong is None else f"was damaged ({wrong})"


# --- the build -----------------------------------------------------------------------------

@lru_cache(maxsize=1)
def plugin_library() -> Path:
    """The built library, verified against its manifest (built now if the cache does not
    hold this version or holds a damaged one). Cached per process: install_plugin checks
    each copy it makes, so a cache file damaged later is still noticed."""
    cxx = compiler()
    target = cache_dir() / build_key(cxx) / PLUGIN_NAME
    if _damage(target) is None:  # the common case: no lock needed to read a verified library
        return target
    return _build(cxx, target)


def _build(cxx: str, target: Path) -> Path:
    folder = target.parent
    try:
        _make_folder(folder)
        lock, writable = _open_lock(folder / LOCK_NAME)
    except OSError as exc:
        where = f" ({exc.filename})" if exc.filename else ""
        raise PluginBuildError(f"cannot build the MUSEN plugin in {folder}: {exc.strerror or exc}{where}; "
                               "set CORESHELL_PLUGIN_CACHE to a folder of your own") from None
    try:
        # Blocking: a second first use waits for the first's build, then finds it below.
        fcntl.flock(lock, fcntl.LOCK_EX)
        problem = _damage(target)
        if problem is None:
            return target
        if problem:
            sys.stderr.write(f"coreshell: the cached MUSEN plugin in {folder} {problem}; rebuilding\n")
            sys.stderr.flush()
        # Only a lock holder builds, so a compiler still running from a recorded group and
        # any temporary file are what a killed builder left.
        _stop_stale_compiler(lock)
        _remove_temp_files(folder)
        _compile(cxx, target, lock if writable else None)
        # Checked while still holding the lock: no other builder is between the library's
        # and the manifest's rename now.
        problem = _damage(target)
        if problem is not None:
            raise PluginBuildError(f"the MUSEN plugin just built in {folder} does not match its manifest: "
                                   f"{problem or 'it is missing'}")
    except OSError as exc:
        # A rename names the file it would replace, not the build's temporary file.
        name = exc.filename2 or exc.filename
        raise PluginBuildError(f"building the MUSEN plugin in {folder} failed: {exc.strerror or exc}"
                               + (f" ({name})" if name else "")) from None
    finally:
        os.close(lock)  # releases the flock
    return target


def _make_folder(folder: Path) -> None:
    """Create the key folder (and what is missing above it) readable and searchable by all."""
    created = []
    for path in (folder, *folder.parents):
        if path.exists():
            break
        created.append(path)
    folder.mkdir(parents=True, exist_ok=True)
    for path in {folder, *created}:
        st = path.stat()
        if st.st_uid == os.getuid() and (st.st_mode & FOLDER_BITS) != FOLDER_BITS:
            os.chmod(path, (st.st_mode & 0o7777) | FOLDER_BITS)


def _open_lock(path: Path) -> tuple[int, bool]:
    """The lock file, read-write if we may (to record the compiler's group in it)."""
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, LOCK_MODE)
    except PermissionError as denied:
        # Another user's lock file: flock works on a read-only descriptor too (locally).
        try:
            return os.open(path, os.O_RDONLY), False
        except OSError:
            raise denied from None
    try:
        if os.fstat(fd).st_uid == os.getuid():
            os.fchmod(fd, LOCK_MODE)  # os.open applied the umask
    except OSError:
        pass
    return fd, True


def _machine() -> str:
    """Where a process group id means something: this host and pid namespace (the cache may
    be on a file system that other machines or containers share)."""
    try:
        namespace = os.readlink("/proc/self/ns/pid")
    except OSError:
        namespace = "-"
    return f"{socket.gethostname()} {namespace}".replace("\n", " ")


def _record_group(lock: int | None, pgid: int | None) -> None:
    if lock is None:
        return
    os.ftruncate(lock, 0)
    if pgid is not None:
        os.pwrite(lock, f"{pgid} {_machine()}\n".encode(), 0)
        os.fsync(lock)  # a builder killed right after must leave it readable


def _group_processes(pgid: int) -> list[tuple[int, str]]:
    """(pid, comm) of the live (not zombie) processes in a process group, from /proc."""
    found = []
    try:
        entries = os.listdir("/proc")
    except OSError:
        return found
    for entry in entries:
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat", "rb") as f:
                stat = f.read().decode(errors="replace")
        except OSError:
            continue
        # "pid (comm) state ppid pgrp ...": comm may hold spaces and parentheses.
        start, end = stat.find("("), stat.rfind(")")
        fields = stat[end + 2:].split()
        if start < 0 or len(fields) < 3:
            continue
        if int(fields[2]) == pgid and fields[0] not in ("Z", "X"):
            found.append((int(entry), stat[start + 1:end]))
    return found


def _stop_stale_compiler(lock: int) -> None:
    """Kill the compiler of a builder that was killed, if it still runs."""
    try:
        record = os.pread(lock, 4096, 0).decode(errors="replace").split(None, 1)
        pgid = int(record[0])
    except (OSError, ValueError, IndexError):
        return
    if len(record) != 2 or record[1].strip() != _machine() or pgid <= 1 or pgid == os.getpgrp():
        return
    members = _group_processes(pgid)
    if not members or not all(_COMPILER_STAGE.match(comm) for _, comm in members):
        return
    try:
        os.killpg(pgid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        return
    deadline = time.monotonic() + 5.0
    while _group_processes(pgid) and time.monotonic() < deadline:
        time.sleep(0.02)


def _remove_temp_files(folder: Path) -> None:
    for path in folder.glob(TEMP_PREFIX + "*"):
        try:
            path.unlink()
        except (FileNotFoundError, PermissionError, IsADirectoryError):
            pass


def _die_with_parent():
    """A preexec function that makes the kernel SIGKILL the compiler driver when this process
    dies (also of SIGKILL, where no Python code runs); None where prctl is not available.
    (The death signal is tied to the thread that forks; it waits for the compiler, so it
    lives as long as the build.)"""
    from wrapper.signals import _prctl, set_parent_death_signal

    if _prctl() is None:  # (looked up now, before the fork)
        return None
    parent = os.getpid()
    return lambda: set_parent_death_signal(signal.SIGKILL, parent)


def _compile(cxx: str, target: Path, lock: int | None) -> None:
    folder = target.parent
    fd, tmp = tempfile.mkstemp(prefix=TEMP_PREFIX, suffix=".so", dir=folder)
    os.close(fd)
    units = [str(p) for p in sources() if p.suffix == ".cpp"]
    cmd = [cxx, *FLAGS, *(f"-I{d}" for d in include_dirs()), *units, "-o", tmp]
    proc = None
    try:
        try:
            # Its own process group (so the whole compile, cc1plus, as and ld included, can
            # be killed at once) that dies with us.
            proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                                    stderr=subprocess.PIPE, text=True, start_new_session=True,
                                    preexec_fn=_die_with_parent())
        except OSError as exc:
            raise PluginBuildError(f"the C++ compiler {cxx} does not run: {exc.strerror or exc}") from None
        _record_group(lock, proc.pid)
        try:
            _, err = proc.communicate(timeout=COMPILE_TIMEOUT)
        except subprocess.TimeoutExpired:
            raise PluginBuildError(f"building the MUSEN plugin ({cxx}) took more than "
                                   f"{COMPILE_TIMEOUT} s and was stopped") from None
        if proc.returncode != 0:
            tail = " | ".join(err.strip().splitlines()[-3:])
            raise PluginBuildError(f"building the MUSEN plugin failed ({cxx}): {tail}")
        _finish(tmp, target, cxx)
    except BaseException:
        # Interrupted (KeyboardInterrupt, SystemExit, a timeout, ...): stop the whole
        # compile. Only while the driver is not reaped is its pid (the group id) surely ours.
        if proc is not None and proc.returncode is None:
            try:
                os.killpg(proc.pid, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                pass
            proc.wait()
        raise
    finally:
        if proc is not None:
            _record_group(lock, None)  # done: a later builder must not act on a recycled id
            for pipe in (proc.stdout, proc.stderr):
                pipe.close()
        if os.path.exists(tmp):
            os.unlink(tmp)


def _finish(tmp: str, target: Path, cxx: str) -> None:
    """Put a built library in place, then its manifest."""
    size, sha = _digest(tmp)
    if size == 0:
        raise PluginBuildError(f"the C++ compiler {cxx} reported success but wrote an empty library")
    os.chmod(tmp, LIBRARY_MODE)  # mkstemp made it 0600, a linker 0711 or the umask's
    with open(tmp, "rb") as f:
        os.fsync(f.fileno())  # on disk before the rename, so a crash cannot leave it empty
    os.replace(tmp, target)
    manifest = {"library": PLUGIN_NAME, "size": size, "sha256": sha,
                "compiler": _compiler_identity(cxx), "flags": " ".join(FLAGS)}
    fd, tmp_manifest = tempfile.mkstemp(prefix=TEMP_PREFIX, suffix=".json", dir=target.parent)
    try:
        with os.fdopen(fd, "w") as f:
            json.dump(manifest, f, indent=1)
            f.write("\n")
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp_manifest, MANIFEST_MODE)
        os.replace(tmp_manifest, target.parent / MANIFEST_NAME)
    finally:
        if os.path.exists(tmp_manifest):
            os.unlink(tmp_manifest)


def install_plugin(folder: Path) -> Path:
    """Put a copy of the library into a run folder as ``musen_plugin.so`` (its own inode),
    checked against the cache's manifest: a cache file damaged since this process verified
    it is rebuilt (once) rather than copied into the run."""
    dest = Path(folder) / PLUGIN_NAME
    tmp = dest.with_name(f".{PLUGIN_NAME}.tmp")
    wrong = None
    for _ in range(2):
        source = plugin_library()
        manifest = read_manifest(source.parent)
        if tmp.exists():
            tmp.unlink()
        shutil.copyfile(source, tmp)
        size, sha = _digest(tmp)  # the bytes the run will load, not the cache's
        wrong = "no manifest" if manifest is None else _mismatch(size, sha, manifest)
        if wrong is None:
            os.chmod(tmp, LIBRARY_MODE)
            os.replace(tmp, dest)
            return dest
        tmp.unlink()
        # Verify the cache again (and rebuild it if it is damaged) before the second copy.
        clear = getattr(plugin_library, "cache_clear", None)
        if clear is not None:
            clear()
    raise PluginBuildError(f"the MUSEN plugin copied from {source} into {folder} does not match its "
                           f"manifest ({wrong}), also after checking the cache again")
