"""Worker processes that die with their parent, from their first moment.

A spawned worker unpickles its target and arguments before it runs a line of its own,
and that imports their modules (torch among them: seconds on a loaded machine). A parent
killed in those seconds would leave the worker importing, then driving, for nobody.
:func:`run_detached` is a target in a module that imports next to nothing: it asks Linux
to kill the process when its parent dies (``PR_SET_PDEATHSIG``), ends at once if the
parent is already gone, and only then unpickles and calls the real work.
"""

from __future__ import annotations

import ctypes
import os
import pickle
import signal
from collections.abc import Callable
from typing import Any

PR_SET_PDEATHSIG = 1


def die_with_parent(parent_pid: int) -> None:
    """Ask Linux to kill this process when its parent dies (even by SIGKILL), and end at
    once if it already has (the window the request cannot cover)."""
    try:
        libc = ctypes.CDLL("libc.so.6", use_errno=True)
        libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
    except OSError:  # not Linux: only the check below
        pass
    if os.getppid() != parent_pid:  # orphaned before the request took effect
        os._exit(1)


def payload(fn: Callable[..., Any], *args: Any) -> bytes:
    """``fn`` and ``args`` pickled, for :func:`run_detached`."""
    return pickle.dumps((fn, args), protocol=pickle.HIGHEST_PROTOCOL)


def run_detached(parent_pid: int, work: bytes, *extra: Any) -> None:
    """The target of a worker process: :func:`die_with_parent`, then ``fn(*args, *extra)``
    of the pickled ``work`` (``extra``: what must travel by inheritance, such as a queue)."""
    die_with_parent(parent_pid)
    fn, args = pickle.loads(work)
    fn(*args, *extra)
