"""MAVLink FTP: we implement none of it, and say so at once with a NAK, as autopilots without MAVFTP
do. Ground stations (MAVProxy, QGC) then fall back to the plain parameter protocol instead of waiting
for their FTP requests to time out. Pure: typed messages in and out.
"""

from __future__ import annotations

import struct

from sitl_iasmc.mavconst import MAV_FTP_ERR_UNKNOWNCOMMAND
from sitl_iasmc.messages import FileTransfer, addressed_to

OP_NAK = 129
PAYLOAD_BYTES = 251
_HEADER = struct.Struct("<HBBBBBBI")  # seq, session, opcode, size, req_opcode, burst_complete, padding, offset


def nak_for(req: FileTransfer, sysid: int, compid: int) -> FileTransfer | None:
    """The FILE_TRANSFER_PROTOCOL NAK answering req, or None if it is not for us."""
    if not addressed_to(req.target, sysid, compid):
        return None
    seq, session, opcode, *_ = _HEADER.unpack_from(req.payload.ljust(_HEADER.size, b"\0"))
    header = _HEADER.pack((seq + 1) & 0xFFFF, session, OP_NAK, 1, opcode, 0, 0, 0)
    body = (header + bytes([MAV_FTP_ERR_UNKNOWNCOMMAND])).ljust(PAYLOAD_BYTES, b"\0")
    return FileTransfer(body, req.source)
