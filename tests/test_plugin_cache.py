"""The plugin cache (wrapper/run/lammps/plugin_build.py) trusts only what it has checked.

A real build takes 7-11 s on a shared 2-core machine, so all but the last test use a fake
compiler: a shell script that prints a version (the cache key reads it), records each
compile, runs a child named ``cc1plus`` (``sleep``, as a real g++ runs its stages) and
writes known bytes to its ``-o`` file. ``FAKE_CXX_SLEEP`` sets how long that child runs
(the key does not depend on it).
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from wrapper.errors import CoreShellError
from wrapper.run.lammps import plugin_build

REPO = Path(__file__).resolve().parents[1]
MANIFEST = "musen_plugin.json"  # the library's size and SHA-256, beside it
FAKE_LIBRARY = b"\x7fELF fake musen plugin\n" * 6000  # about the size of the real one
SCRIPT = """#!/bin/sh
T='{tools}'
if [ "$1" = "--version" ]; then echo "fake-g++ (test) 1.0"; exit 0; fi
out=
while [ $# -gt 0 ]; do
  if [ "$1" = "-o" ]; then out="$2"; fi
  shift
done
echo "$$" >> "$T/compiles"
"$T/cc1plus" "${{FAKE_CXX_SLEEP:-0}}" &
child=$!
echo "$child" >> "$T/children"
wait "$child"
cat "$T/payload" > "$out"
"""


class Fake:
    def __init__(self, tools: Path):
        self.tools = tools

    def lines(self, name: str) -> list[int]:
        path = self.tools / name
        return [int(x) for x in path.read_text().split()] if path.exists() else []

    @property
    def compiles(self) -> int:
        return len(self.lines("compiles"))

    def env(self, **extra: str) -> dict[str, str]:
        return {**os.environ, **extra}


@pytest.fixture
def fake(tmp_path, monkeypatch):
    tools = tmp_path / "tools"
    tools.mkdir()
    (tools / "payload").write_bytes(FAKE_LIBRARY)
    os.symlink(shutil.which("sleep"), tools / "cc1plus")
    script = tools / "fake-g++"
    script.write_text(SCRIPT.format(tools=tools))
    script.chmod(0o755)
    monkeypatch.setenv("CXX", str(script))
    monkeypatch.setenv("CORESHELL_PLUGIN_CACHE", str(tmp_path / "cache"))
    monkeypatch.setenv("FAKE_CXX_SLEEP", "0")
    plugin_build.plugin_library.cache_clear()
    yield Fake(tools)
    plugin_build.plugin_library.cache_clear()
    for pid in Fake(tools).lines("children"):  # never leave a sleeping child behind
        if _alive(pid) and _comm(pid) == "cc1plus":
            os.kill(pid, signal.SIGKILL)


def _key_folder() -> Path:
    return plugin_build.cache_dir() / plugin_build.build_key(plugin_build.compiler())


def _comm(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/comm").read_text().strip()
    except OSError:
        return ""


def _alive(pid: int) -> bool:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat[stat.rfind(")") + 2:].split()[0] not in ("Z", "X")


def _assert_verified(folder: Path) -> None:
    manifest = json.loads((folder / MANIFEST).read_text())
    assert (folder / plugin_build.PLUGIN_NAME).read_bytes() == FAKE_LIBRARY
    assert manifest["size"] == len(FAKE_LIBRARY)
    assert manifest["sha256"] == hashlib.sha256(FAKE_LIBRARY).hexdigest()


def _wait_for(condition, what: str, timeout: float = 30.0) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.01)


def test_a_build_is_verified_once_and_reused(fake, capsys):
    lib = plugin_build.plugin_library()
    assert fake.compiles == 1 and lib.parent == _key_folder()
    _assert_verified(lib.parent)
    plugin_build.plugin_library.cache_clear()
    assert plugin_build.plugin_library() == lib and fake.compiles == 1
    assert capsys.readouterr().err == ""  # a first build and a verified library: no message


@pytest.mark.parametrize("size", [50000, 0], ids=["truncated", "empty"])
def test_damaged_library_is_rebuilt(fake, capsys, size):
    lib = plugin_build.plugin_library()
    os.truncate(lib, size)
    plugin_build.plugin_library.cache_clear()
    assert plugin_build.plugin_library() == lib and fake.compiles == 2
    _assert_verified(lib.parent)
    err = capsys.readouterr().err.splitlines()
    assert err == [f"coreshell: the cached MUSEN plugin in {lib.parent} was damaged "
                   f"(size {size}, expected {len(FAKE_LIBRARY)}); rebuilding"]
    plugin_build.plugin_library.cache_clear()
    assert plugin_build.plugin_library() == lib and fake.compiles == 2  # and now trusted


def test_library_without_manifest_is_rebuilt(fake, capsys):
    folder = _key_folder()  # a cache made before manifests: the library alone
    folder.mkdir(parents=True)
    (folder / plugin_build.PLUGIN_NAME).write_bytes(b"a library of an older version")
    lib = plugin_build.plugin_library()
    assert fake.compiles == 1
    _assert_verified(lib.parent)
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and "has no manifest" in err[0] and err[0].endswith("; rebuilding")


def test_install_notices_a_cache_damaged_after_it_was_verified(fake, tmp_path, capsys):
    lib = plugin_build.plugin_library()  # verified, and remembered by this process
    lib.write_bytes(FAKE_LIBRARY[::-1])  # damaged in place, same size (mid-campaign)
    run = tmp_path / "run"
    run.mkdir()
    dest = plugin_build.install_plugin(run)
    assert dest.read_bytes() == FAKE_LIBRARY and fake.compiles == 2
    assert os.stat(dest).st_mode & 0o777 == 0o755
    _assert_verified(lib.parent)
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and "was damaged (SHA-256" in err[0]
    assert sorted(p.name for p in run.iterdir()) == [plugin_build.PLUGIN_NAME]


def test_install_raises_if_the_copy_stays_wrong(fake, tmp_path, monkeypatch):
    plugin_build.plugin_library()

    def bad_copy(src, dst):
        Path(dst).write_bytes(b"not what was copied")

    monkeypatch.setattr(plugin_build.shutil, "copyfile", bad_copy)
    run = tmp_path / "run"
    run.mkdir()
    with pytest.raises(plugin_build.PluginBuildError, match="does not match its manifest") as info:
        plugin_build.install_plugin(run)
    assert isinstance(info.value, CoreShellError) and "\n" not in str(info.value)
    assert list(run.iterdir()) == []  # neither a wrong library nor a temporary copy


CONCURRENT = """
import sys, time
from pathlib import Path
from wrapper.run.lammps import plugin_build
plugin_build.build_key(plugin_build.compiler())  # the slow imports before the start signal
Path(sys.argv[1]).touch()
while not Path(sys.argv[2]).exists():
    time.sleep(0.002)
print(plugin_build.plugin_library())
"""


def test_two_first_uses_compile_once(fake, tmp_path):
    env = fake.env(FAKE_CXX_SLEEP="1")
    go = tmp_path / "go"
    procs = [subprocess.Popen([sys.executable, "-c", CONCURRENT, str(tmp_path / f"ready{i}"), str(go)],
                              cwd=REPO, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for i in range(2)]
    try:
        _wait_for(lambda: all((tmp_path / f"ready{i}").exists() for i in range(2)), "both processes")
        go.touch()
        outs = [p.communicate(timeout=60) for p in procs]
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
                p.wait()
    assert [p.returncode for p in procs] == [0, 0], outs
    assert outs[0][0] == outs[1][0] and outs[0][1] == outs[1][1] == ""
    assert fake.compiles == 1
    _assert_verified(_key_folder())


def test_stale_temp_files_are_removed_by_the_next_build(fake):
    lib = plugin_build.plugin_library()
    stale = [lib.parent / ".build-k1ll3d.so", lib.parent / ".build-0rphan.json"]
    for path in stale:
        path.write_bytes(b"left by a killed builder")
    os.truncate(lib, 1000)
    plugin_build.plugin_library.cache_clear()
    plugin_build.plugin_library()
    assert fake.compiles == 2 and not any(p.exists() for p in stale)
    assert sorted(p.name for p in lib.parent.iterdir()) == [".build.lock", MANIFEST,
                                                            plugin_build.PLUGIN_NAME]


def test_cache_is_readable_by_others_whatever_the_umask(fake, tmp_path):
    old = os.umask(0o077)
    try:
        lib = plugin_build.plugin_library()
        dest = plugin_build.install_plugin(tmp_path)
    finally:
        os.umask(old)
    assert os.stat(lib).st_mode & 0o777 == 0o755
    assert os.stat(lib.parent / MANIFEST).st_mode & 0o777 == 0o644
    assert os.stat(lib.parent).st_mode & 0o055 == 0o055
    assert os.stat(dest).st_mode & 0o777 == 0o755


def test_interrupted_build_stops_its_compiler(fake, monkeypatch):
    monkeypatch.setenv("FAKE_CXX_SLEEP", "30")

    def interrupt(signum, frame):
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGALRM, interrupt)
    try:
        signal.setitimer(signal.ITIMER_REAL, 1.5)
        with pytest.raises(KeyboardInterrupt):
            plugin_build.plugin_library()
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
    [child] = fake.lines("children")
    _wait_for(lambda: not _alive(child), "the compiler's child to die", timeout=5)
    folder = _key_folder()
    assert not list(folder.glob(".build-*"))
    assert (folder / ".build.lock").read_text() == ""  # no group left recorded


def test_killed_builder_leaves_no_compiler_and_no_temp_file(fake, monkeypatch):
    builder = subprocess.Popen(
        [sys.executable, "-c", "from wrapper.run.lammps import plugin_build as p; p.plugin_library()"],
        cwd=REPO, env=fake.env(FAKE_CXX_SLEEP="30"), stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        _wait_for(lambda: fake.lines("children"), "the fake compiler's child")
    finally:
        builder.kill()  # SIGKILL: no Python code of the builder runs
        builder.wait()
    [child] = fake.lines("children")
    folder = _key_folder()
    assert _alive(child) and list(folder.glob(".build-*.so"))  # what a killed build leaves
    monkeypatch.setenv("FAKE_CXX_SLEEP", "0")
    lib = plugin_build.plugin_library()
    assert not _alive(child)
    [driver, _] = fake.lines("compiles")
    assert not _alive(driver)
    assert not list(folder.glob(".build-*"))
    _assert_verified(lib.parent)


def test_real_build_is_verified_and_readable(monkeypatch):
    """The real compiler, in the cache the other tests use (built there once)."""
    monkeypatch.delenv("CXX", raising=False)
    plugin_build.plugin_library.cache_clear()
    try:
        lib = plugin_build.plugin_library()
    finally:
        plugin_build.plugin_library.cache_clear()
    manifest = json.loads((lib.parent / MANIFEST).read_text())
    data = lib.read_bytes()
    assert data[:4] == b"\x7fELF" and manifest["size"] == len(data)
    assert manifest["sha256"] == hashlib.sha256(data).hexdigest()
    assert os.stat(lib).st_mode & 0o044 == 0o044
