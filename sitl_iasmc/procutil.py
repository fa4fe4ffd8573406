"""Child processes that cannot outlive the process that started them."""

from __future__ import annotations

import ctypes
import os
import resource
import signal
import sys
import time

_STARTED = time.monotonic()

PR_SET_PDEATHSIG = 1


def process_usage() -> dict[str, float]:
    """CPU time (user + system), peak RSS and wall time of this process so far."""
    ru = resource.getrusage(resource.RUSAGE_SELF)
    return {"cpu_s": ru.ru_utime + ru.ru_stime, "rss_mb": ru.ru_maxrss / 1024.0, "wall_s": time.monotonic() - _STARTED}


DIE_WITH_ENV = "SITL_IASMC_DIE_WITH"  # the pid of the process a sitl-iasmc child must not outlive


def die_with_parent() -> None:
    """The calling process gets SIGTERM when its parent dies, however it dies (Linux prctl; elsewhere a
    no-op). Without it a parent killed by `timeout` or SIGKILL leaves its vehicle and controller flying
    forever, each in its own session.

    As a preexec_fn only for a child that is not sitl-iasmc (a peer in a test): with any preexec_fn, CPython
    runs the os.register_at_fork hooks in the parent, and a Ctrl-C that arrives during the fork is handled
    inside one of them (logging's) and lost. Our own children are told by child_env instead."""
    if sys.platform.startswith("linux"):
        try:
            ctypes.CDLL("libc.so.6", use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
        except OSError:
            pass


def child_env(env: dict[str, str]) -> dict[str, str]:
    """env for a sitl-iasmc child that must die with this process (die_with_parent_if_asked, at its start)."""
    return {**env, DIE_WITH_ENV: str(os.getpid())}


def die_with_parent_if_asked() -> None:
    """First thing in every sitl-iasmc process: if child_env asked, die with that parent; and if the parent
    died before this line, stop now (the death signal is only for a parent that dies afterwards)."""
    parent = os.environ.pop(DIE_WITH_ENV, None)  # not for this process's own children
    if parent is None:
        return
    die_with_parent()
    if parent.isdigit() and os.getppid() != int(parent):
        raise SystemExit(128 + signal.SIGTERM)
