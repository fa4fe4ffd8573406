"""MAVLink 2 message signing: the key file, and keeping the signing clock on the wall clock.

The key is 32 raw bytes in a file only its owner may read. pymavlink's pitfalls (DESIGN.md section 7):
the key must be bytes; it advances the signing timestamp by one unit per message only, so a process
that sends little falls behind the wall clock and a peer started later rejects it as a replay. We move
the timestamp up to the wall clock before every send. The key itself is never logged.
"""

from __future__ import annotations

import os
import stat
import time
from pathlib import Path

KEY_BYTES = 32
_EPOCH_2015 = 1420070400  # MAVLink signing time: 10 us units since 2015-01-01 00:00 UTC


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


def signing_now() -> int:
    return int((time.time() - _EPOCH_2015) * 100_000)


def enable(conn, key: bytes, link_id: int) -> None:
    """Sign everything sent and accept only correctly signed, fresh messages."""
    conn.setup_signing(key, sign_outgoing=True, allow_unsigned_callback=lambda *_: False, link_id=link_id)


def catch_up(mav) -> None:
    """Move the signing timestamp up to the wall clock (never back)."""
    now = signing_now()
    if mav.signing.timestamp < now:
        mav.signing.timestamp = now


def write_key(path: str | Path) -> bytes:
    """A fresh random key, written with owner-only permissions."""
    key = os.urandom(KEY_BYTES)
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "wb") as f:
        f.write(key)
    return key
