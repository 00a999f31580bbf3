"""Worker processes that end when their parent dies and leave the signals to it.

Every command that computes in parallel takes its pool from :func:`process_pool`:

- a worker dies with its parent (``kill -9`` of the command leaves no worker computing,
  idle, or saving results): on Linux the kernel sends it SIGKILL when the parent ends
  (``prctl(PR_SET_PDEATHSIG)``); elsewhere a thread of the worker polls its parent's pid;
- a worker ignores SIGINT (Ctrl-C reaches every process of the terminal's group: the parent
  handles it, ends the pool and prints one line, where each worker would print a traceback)
  and takes SIGTERM's default action (``Pool.terminate`` ends the workers with it).
"""

from __future__ import annotations

import contextlib
import ctypes
import multiprocessing
import multiprocessing.pool
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator
from typing import Any

PR_SET_PDEATHSIG = 1
"""prctl(2): the signal a process gets when its parent dies."""

POLL_SECONDS = 0.5
"""How often a worker without prctl checks that its parent lives."""

_HANDLED = {signal.SIGINT, signal.SIGTERM}


def _kernel_kills_orphans(sig: int) -> bool:
    """Asks Linux to send ``sig`` to this process when its parent dies; False elsewhere."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        return int(libc.prctl(PR_SET_PDEATHSIG, sig, 0, 0, 0)) == 0
    except (OSError, AttributeError):
        return False


def _watch_parent(parent: int) -> None:
    while os.getppid() == parent:
        time.sleep(POLL_SECONDS)
    os._exit(1)


def end_with_parent(parent: int, sig: int = signal.SIGKILL) -> None:
    """Makes this process (a child of ``parent``) end when ``parent`` dies."""
    if not _kernel_kills_orphans(sig):
        threading.Thread(target=_watch_parent, args=(parent,), daemon=True).start()
    # The parent may have died before the request took effect (the child was then given to
    # another process): checked after it, so no death goes unnoticed.
    if os.getppid() != parent:
        os._exit(1)


def _start_worker(parent: int, initializer: Callable[..., None] | None,
                  initargs: tuple[Any, ...]) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    # (blocked by the parent around the fork, so that none arrived before these handlers)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, _HANDLED)
    end_with_parent(parent)
    pin_blas_threads()
    if initializer is not None:
        initializer(*initargs)


def pin_blas_threads() -> None:
    """One BLAS thread in this process: the pool's workers already fill the cores, and
    OpenBLAS's own threads on top of them spin against each other (a 1500×91 least-squares
    fit of ``auto``'s surrogate ran 30–100 times slower so).  Workers are forked after numpy
    is loaded, so the environment variables are too late; threadpoolctl sets it at run time."""
    from threadpoolctl import threadpool_limits

    threadpool_limits(1, user_api="blas")


def start_pool(processes: int, initializer: Callable[..., None] | None = None,
               initargs: tuple[Any, ...] = ()) -> multiprocessing.pool.Pool:
    """A pool of ``processes`` forked workers (see the module's documentation); the caller
    terminates it."""
    ctx = multiprocessing.get_context("fork")
    blocked = signal.pthread_sigmask(signal.SIG_BLOCK, _HANDLED)
    try:
        return ctx.Pool(processes, initializer=_start_worker,
                        initargs=(os.getpid(), initializer, initargs))
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, blocked)


@contextlib.contextmanager
def process_pool(processes: int, initializer: Callable[..., None] | None = None,
                 initargs: tuple[Any, ...] = ()) -> Iterator[multiprocessing.pool.Pool]:
    """:func:`start_pool`, terminated when the block ends, however it ends."""
    pool = start_pool(processes, initializer, initargs)
    try:
        yield pool
    finally:
        pool.terminate()
        pool.join()


def child_ends_with_parent() -> Callable[[], None]:
    """A ``preexec_fn`` for :mod:`subprocess`: the child program gets SIGTERM when this
    process dies (on Linux; elsewhere nothing is done, a program cannot be watched from
    inside)."""
    parent = os.getpid()

    def setup() -> None:
        _kernel_kills_orphans(signal.SIGTERM)
        if os.getppid() != parent:
            os._exit(1)

    return setup
