"""Reading a .tlog (ours or MAVProxy's): the messages a flight is rebuilt from, as plain values.

pymavlink's log reader does the parsing (robust to a cut last record and to other peers' traffic);
what comes out is the DEBUG_FLOAT_ARRAYs (link/telemetry.py) and the STATUSTEXTs, in file order.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from sitl_iasmc.link.mavlink import mavutil


@dataclass(frozen=True, slots=True)
class FloatArray:
    """A DEBUG_FLOAT_ARRAY."""

    time_usec: int
    name: str
    array_id: int
    data: list[float]


@dataclass(frozen=True, slots=True)
class Text:
    """A STATUSTEXT."""

    text: str


def read(path: str | Path) -> Iterator[FloatArray | Text]:
    """Every DEBUG_FLOAT_ARRAY and STATUSTEXT in the tlog at `path`, in the order recorded."""
    log = mavutil.mavlink_connection(str(path), dialect="common", robust_parsing=True)
    try:
        while (m := log.recv_match(type=["DEBUG_FLOAT_ARRAY", "STATUSTEXT"])) is not None:
            if m.get_type() == "STATUSTEXT":
                yield Text(m.text)
            else:
                yield FloatArray(m.time_usec, m.name, m.array_id, m.data)
    finally:
        log.close()
