"""Small helpers for writing results atomically and reading them strictly."""

from __future__ import annotations

import json
import math
import os
import shutil
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Iterator


def _clean(value: Any) -> Any:
    """Make a value JSON-safe: numpy scalars to Python, NaN/inf to None."""
    if isinstance(value, dict):
        return {str(k): _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    if hasattr(value, "item") and not isinstance(value, (str, bytes)):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def json_text(data: Any) -> str:
    """Deterministic JSON text (sorted keys, full float precision)."""
    return json.dumps(_clean(data), indent=2, sort_keys=True) + "\n"


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextmanager
def replaced_atomically(path: Path) -> Iterator[Path]:
    """Yield a fresh temporary path beside ``path`` (a name of this process's own) to write
    a file to; on success it replaces ``path`` by a rename, on failure it is removed."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def write_text_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file in the same folder and a rename."""
    with replaced_atomically(Path(path)) as tmp:
        tmp.write_text(text, encoding="utf-8", newline="\n")


def new_stage(out_dir: Path) -> Path:
    """A fresh temporary folder beside ``out_dir`` to build a result in."""
    out_dir = Path(out_dir)
    parent = out_dir.resolve().parent
    parent.mkdir(parents=True, exist_ok=True)
    stage = Path(tempfile.mkdtemp(dir=parent, prefix=f".{out_dir.name}.", suffix=".tmp"))
    os.chmod(stage, 0o777 & ~_umask())  # mkdtemp makes it private; a result is not
    return stage


def check_replaceable(out_dir: Path, own_files: set[str]) -> None:
    """Refuse to overwrite a folder that holds anything but this tool's own files."""
    from wrapper.errors import ParameterError

    out_dir = Path(out_dir)
    if out_dir.exists():
        if not out_dir.is_dir():
            raise ParameterError(f"{out_dir} exists and is not a folder")
        foreign = sorted(p.name for p in out_dir.iterdir() if p.name not in own_files)
        if foreign:
            raise ParameterError(
                f"{out_dir} already holds other files ({', '.join(foreign[:3])}); "
                "choose a new folder or remove it"
            )


def publish(stage: Path, out_dir: Path) -> None:
    """Put the finished ``stage`` folder in place of ``out_dir`` (renames only).

    A previous result in ``out_dir`` is moved aside first and removed afterwards, so a
    reader sees either the old folder or the new one, never a mixture.
    """
    stage, out_dir = Path(stage), Path(out_dir)
    if out_dir.exists():
        old = Path(tempfile.mkdtemp(dir=out_dir.resolve().parent, prefix=f".{out_dir.name}.", suffix=".old"))
        os.rmdir(old)
        os.rename(out_dir, old)
        os.rename(stage, out_dir)
        shutil.rmtree(old, ignore_errors=True)
    else:
        os.rename(stage, out_dir)


@contextmanager
def staged_directory(out_dir: Path, own_files: set[str] | None = None) -> Iterator[Path]:
    """Yield a temporary folder beside ``out_dir``; on success it becomes ``out_dir``.

    If the body raises, nothing reaches ``out_dir`` (it is not even created).
    """
    if own_files is not None:
        check_replaceable(out_dir, own_files)
    stage = new_stage(out_dir)
    try:
        yield stage
        publish(stage, out_dir)
    finally:
        shutil.rmtree(stage, ignore_errors=True)


def fmt(value: float) -> str:
    """Shortest text that reads back as exactly the same float."""
    return repr(float(value))


def fmt_all(values: Any) -> list[str]:
    """:func:`fmt` of every number of ``values`` (a numpy array or a sequence), without a
    call per number: a table of a long run is tens of thousands of them."""
    return [repr(float(v)) for v in (values.tolist() if hasattr(values, "tolist") else values)]
