"""MAVLink 2 message signing: the key file, and keeping the signing clock on the wall clock.

The key is 32 raw bytes in a file only its owner may read. pymavlink's pitfalls:
the key must be bytes; it advances the signing timestamp by one unit per message only, so a process
that sends little falls behind the wall clock and a peer started later rejects it as a replay. We move
the timestamp up to the wall clock before every send. The key itself is never logged.

Test and debug knob: $SITL_IASMC_SIGNING_LAG_S (seconds, default 0) starts a process's signing
timestamp that far behind the wall clock, as if it had run that long on pymavlink's own clock: the test
of a peer started a minute later (tests/integration/test_signing.py) sets 61 instead of waiting 61 s.
"""

from __future__ import annotations

import os
import stat
import time
from pathlib import Path

KEY_BYTES = 32
_EPOCH_2015 = 1420070400  # MAVLink signing time: 10 us units since 2015-01-01 00:00 UTC
LAG_ENV = "SITL_IASMC_SIGNING_LAG_S"
UNITS_PER_S = 100_000


class SigningKeyError(ValueError):
    """A key file that cannot be used; the message says why, never what the key is."""


def load_key(path: str | Path) -> bytes:
    p = Path(path)
    try:
        st = p.stat()
        data = p.read_bytes()
    except OSError as exc:
        raise SigningKeyError(f"--signing-key {p}: cannot read ({exc.strerror})") from None
    if len(data) != KEY_BYTES:
        raise SigningKeyError(f"--signing-key {p}: must hold exactly {KEY_BYTES} bytes (it holds {len(data)})")
    if st.st_mode & (stat.S_IRWXG | stat.S_IRWXO):
        raise SigningKeyError(
            f"--signing-key {p}: readable by others (mode {stat.S_IMODE(st.st_mode):o}); chmod 600 it"
        )
    return data


def signing_now(wall_s: float | None = None) -> int:
    """The signing clock at wall_s (Unix seconds; default: now)."""
    return int(((time.time() if wall_s is None else wall_s) - _EPOCH_2015) * UNITS_PER_S)


def lag_s() -> float:
    """$SITL_IASMC_SIGNING_LAG_S, the test knob (module docstring)."""
    raw = os.environ.get(LAG_ENV, "")
    try:
        return float(raw) if raw else 0.0
    except ValueError:
        raise SigningKeyError(f"${LAG_ENV}={raw!r}: expected seconds (a number)") from None


def enable(conn, key: bytes, link_id: int) -> None:
    """Sign everything sent and accept only correctly signed, fresh messages."""
    start = signing_now() - int(lag_s() * UNITS_PER_S)
    conn.setup_signing(
        key, sign_outgoing=True, allow_unsigned_callback=lambda *_: False, initial_timestamp=start, link_id=link_id
    )


def catch_up(mav, wall_s: float | None = None) -> None:
    """Move the signing timestamp up to the wall clock (never back)."""
    now = signing_now(wall_s)
    if mav.signing.timestamp < now:
        mav.signing.timestamp = now


def write_key(path: str | Path) -> bytes:
    """A fresh random key, written with owner-only permissions."""
    key = os.urandom(KEY_BYTES)
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "wb") as f:
        f.write(key)
    return key
