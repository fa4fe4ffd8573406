"""Child processes that cannot outlive the process that started them."""

from __future__ import annotations

import ctypes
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


def die_with_parent() -> None:
    """preexec_fn for subprocess.Popen: the child gets SIGTERM when its parent dies, however it dies
    (Linux prctl; elsewhere a no-op). Without it a parent killed by `timeout` or SIGKILL leaves its
    vehicle and controller flying forever, each in its own session."""
    if sys.platform.startswith("linux"):
        try:
            ctypes.CDLL("libc.so.6", use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
        except OSError:
            pass
