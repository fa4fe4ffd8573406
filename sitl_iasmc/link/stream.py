"""MAVLink 2 over a byte stream (TCP: PX4's simulator link), typed both ways through the one codec.

Unlike a datagram, a stream's frames straddle reads, so the parser keeps its state from one read to the
next; bytes that are no frame are counted and skipped (pymavlink's robust parsing)."""

from __future__ import annotations

from sitl_iasmc.link import codec
from sitl_iasmc.link.mavlink import MAV


class MavlinkStream:
    def __init__(self, sysid: int, compid: int):
        self._out = MAV.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        self._in = MAV.MAVLink(None)
        self._in.robust_parsing = True
        self.bad = 0  # frames that did not check out (CRC, length): dropped

    def pack(self, *items) -> bytes:
        """The frames of these typed messages (sitl_iasmc/messages.py), in order."""
        return b"".join(codec.encode(x).pack(self._out) for x in items)

    def feed(self, data: bytes) -> list:
        """The typed messages whose frames this read completes."""
        msgs = self._in.parse_buffer(data) or []
        good = [x for x in msgs if x.get_type() != "BAD_DATA"]
        self.bad += len(msgs) - len(good)
        return [codec.decode(x) for x in good]
