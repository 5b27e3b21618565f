"""Stop signals as exceptions: SIGINT, SIGTERM and SIGHUP raise :class:`~wrapper.errors.Interrupted`.

A long run or study must stop cleanly when the user presses Ctrl-C, when a batch system
sends SIGTERM at the wall-time limit, or when the terminal goes away (SIGHUP): the code
in between gets the chance to publish what it has (a run folder marked interrupted, the
study table) instead of leaving stage folders and a traceback. The first signal raises;
the ones that follow while the code unwinds are ignored, so the clean-up itself is never
cut short. Handlers can only be installed in the main thread; elsewhere nothing changes.
"""

from __future__ import annotations

import contextlib
import functools
import os
import signal
import threading
from typing import Iterator

from wrapper.errors import Interrupted

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


def _ignore_further(signum: int, frame: object) -> None:  # noqa: ARG001
    return None


def _raise(signum: int, frame: object) -> None:  # noqa: ARG001
    for s in STOP_SIGNALS:
        signal.signal(s, _ignore_further)
    raise Interrupted(signum)


def raise_on_stop_signals(signums: tuple[int, ...] = STOP_SIGNALS) -> None:
    """Make each of ``signums`` raise Interrupted (once) in the main thread, for good
    (a task's fresh process)."""
    for s in signums:
        signal.signal(s, _raise)


@contextlib.contextmanager
def stop_signals_raise(signums: tuple[int, ...] = STOP_SIGNALS) -> Iterator[None]:
    """Within the body, each of ``signums`` raises Interrupted once; the previous handlers
    come back at the end. A no-op outside the main thread."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {s: signal.getsignal(s) for s in signums}
    try:
        for s in signums:
            # A signal the process ignores (nohup: SIGHUP) stays ignored.
            if previous[s] is not signal.SIG_IGN:
                signal.signal(s, _raise)
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler if handler is not None else signal.SIG_DFL)


@functools.lru_cache(maxsize=1)
def _prctl():
    """libc's prctl (None off Linux), looked up once: a child about to exec must not load
    libraries between fork and exec."""
    import ctypes
    import sys

    if not sys.platform.startswith("linux"):
        return None
    try:
        return ctypes.CDLL(None, use_errno=True).prctl
    except (OSError, AttributeError):
        return None


def set_parent_death_signal(signum: int, parent: int | None = None) -> None:
    """Linux: have the kernel send ``signum`` to this process when its parent (the thread
    that forked it) dies, so that a task or compiler never outlives a SIGKILLed
    coordinator. ``parent``: the pid that forked it; if that one is already gone (it died
    before the call took effect), exit at once. Safe between fork and exec once
    :func:`_prctl` has been called in the parent."""
    import ctypes

    prctl = _prctl()
    if prctl is None:
        return
    PR_SET_PDEATHSIG = 1  # <linux/prctl.h>
    prctl(ctypes.c_int(PR_SET_PDEATHSIG), ctypes.c_ulong(int(signum)), ctypes.c_ulong(0), ctypes.c_ulong(0),
          ctypes.c_ulong(0))
    if parent is not None and os.getppid() != parent:
        os._exit(1)
