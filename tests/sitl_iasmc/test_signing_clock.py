"""The signing clock on an injected wall clock: why a long-running sender must catch up (no waiting)."""

import os

import pytest

from sitl_iasmc.link import signing
from sitl_iasmc.link.codec import DatagramParser
from sitl_iasmc.link.mavlink import MAV

KEY = bytes(range(32))
T0 = 1_800_000_000.0  # some wall-clock second


def _signed(timestamp: int) -> MAV.MAVLink:
    mav = MAV.MAVLink(None, srcSystem=1, srcComponent=1)
    mav.signing.secret_key, mav.signing.sign_outgoing, mav.signing.link_id = KEY, True, 1
    mav.signing.timestamp = timestamp
    return mav


def _receiver(wall_s: float) -> DatagramParser:
    """A peer started at wall_s: pymavlink sets its own signing clock from the wall clock then."""
    rx = MAV.MAVLink(None, srcSystem=1, srcComponent=191)
    rx.signing.secret_key, rx.signing.link_id = KEY, 2
    rx.signing.timestamp = signing.signing_now(wall_s)
    return DatagramParser(rx, KEY)


def _heartbeat(mav) -> bytes:
    return MAV.MAVLink_heartbeat_message(2, 12, 0, 0, 3, 3).pack(mav)


@pytest.mark.parametrize("catch_up, accepted", [(False, False), (True, True)])
def test_a_sender_started_61_s_before_its_peer_is_accepted_only_if_it_caught_up(catch_up, accepted):
    sender = _signed(signing.signing_now(T0))  # started at T0; pymavlink advances it per message only
    for _ in range(500):  # a minute of sending little
        _heartbeat(sender)
    later = T0 + 61.0
    if catch_up:
        signing.catch_up(sender, later)
    got = _receiver(later).parse(_heartbeat(sender))
    assert bool(got) == accepted


def test_catch_up_never_moves_the_clock_back():
    mav = _signed(signing.signing_now(T0 + 10))
    signing.catch_up(mav, T0)
    assert mav.signing.timestamp == signing.signing_now(T0 + 10)


def test_the_lag_knob_is_seconds(monkeypatch):
    monkeypatch.setenv(signing.LAG_ENV, "61")
    assert signing.lag_s() == 61.0
    monkeypatch.setenv(signing.LAG_ENV, "a minute")
    with pytest.raises(signing.SigningKeyError, match="SITL_IASMC_SIGNING_LAG_S='a minute'"):
        signing.lag_s()
    monkeypatch.delenv(signing.LAG_ENV)
    assert signing.lag_s() == 0.0 and os.environ.get(signing.LAG_ENV) is None
