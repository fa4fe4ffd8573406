"""A Ctrl-C swallowed where Python only prints "Exception ignored" (a finaliser) is still seen."""

from __future__ import annotations

import os
import signal
import sys

import pytest

from sitl_iasmc import ctrlc


class _SignalledInAFinaliser:
    def __del__(self):
        os.kill(os.getpid(), signal.SIGINT)
        for _ in range(10_000):  # the handler runs at one of these bytecodes, inside the finaliser
            pass


@pytest.fixture
def python_default_sigint():
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)  # (a test worker may ignore it)
    yield
    signal.signal(signal.SIGINT, previous)


def _swallowed(monkeypatch) -> list:
    seen = []
    monkeypatch.setattr(sys, "unraisablehook", lambda u: seen.append(u.exc_type))
    obj = _SignalledInAFinaliser()
    del obj  # its KeyboardInterrupt goes to sys.unraisablehook, not here
    return seen


def test_a_swallowed_ctrl_c_is_raised_again_by_check(python_default_sigint, monkeypatch):
    with ctrlc.kept():
        assert _swallowed(monkeypatch) == [KeyboardInterrupt]
        with pytest.raises(KeyboardInterrupt):
            ctrlc.check()
    ctrlc.check()  # outside, nothing is left noted


def test_without_it_the_ctrl_c_is_lost(python_default_sigint, monkeypatch):
    assert _swallowed(monkeypatch) == [KeyboardInterrupt]
    ctrlc.check()  # nothing noted: this is what `run` did


def test_a_command_started_with_sigint_ignored_keeps_it_ignored():
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        with ctrlc.kept():
            assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
    finally:
        signal.signal(signal.SIGINT, previous)
