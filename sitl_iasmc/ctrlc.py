"""A Ctrl-C that cannot be lost while `run` waits on its children.

Python raises KeyboardInterrupt wherever the main thread is when SIGINT's handler runs. Inside a
finaliser, a weakref or at-fork callback the exception is printed as "ignored" and the command goes on
as if the key had never been pressed: `run` once flew its whole flight and exited 0 after a Ctrl-C that
came as it started the vehicle (a full suite, 2 cores, 2026-12-22 and 2026-12-25). The handler here
raises as Python's own does and also notes the signal, and the waits ask `check()`, so a swallowed one
still ends the command as a Ctrl-C.
"""

from __future__ import annotations

import contextlib
import signal
from collections.abc import Iterator

_seen = False


def _handler(signum, frame):  # noqa: ARG001 - the signal module's signature
    global _seen
    _seen = True
    raise KeyboardInterrupt


@contextlib.contextmanager
def kept() -> Iterator[None]:
    """While inside, a Ctrl-C is noted as well as raised (where SIGINT is Python's default handler:
    a command started with SIGINT ignored keeps it so)."""
    global _seen
    if signal.getsignal(signal.SIGINT) is not signal.default_int_handler:
        yield
        return
    _seen = False
    signal.signal(signal.SIGINT, _handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, signal.default_int_handler)
        _seen = False


def check() -> None:
    """KeyboardInterrupt if a Ctrl-C came inside `kept()` (raised again if it was swallowed)."""
    if _seen:
        raise KeyboardInterrupt
