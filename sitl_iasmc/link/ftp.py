"""MAVLink FTP: we implement none of it, and say so at once with a NAK, as autopilots without MAVFTP
do. Ground stations (MAVProxy, QGC) then fall back to the plain parameter protocol instead of waiting
for their FTP requests to time out.
"""

from __future__ import annotations

import struct

from sitl_iasmc.link.mavlink import MAV

OP_NAK = 129
ERR_UNKNOWN_COMMAND = MAV.MAV_FTP_ERR_UNKNOWNCOMMAND
_HEADER = struct.Struct("<HBBBBBBI")  # seq, session, opcode, size, req_opcode, burst_complete, padding, offset


def nak_for(msg, sysid: int, compid: int):
    """The FILE_TRANSFER_PROTOCOL NAK answering msg, or None if it is not for us."""
    if msg.target_system not in (sysid, 0) or msg.target_component not in (compid, 0):
        return None
    payload = bytes(msg.payload)
    seq, session, opcode, *_ = _HEADER.unpack_from(payload.ljust(_HEADER.size, b"\0"))
    header = _HEADER.pack((seq + 1) & 0xFFFF, session, OP_NAK, 1, opcode, 0, 0, 0)
    body = (header + bytes([ERR_UNKNOWN_COMMAND])).ljust(251, b"\0")
    return MAV.MAVLink_file_transfer_protocol_message(0, msg.get_srcSystem(), msg.get_srcComponent(), list(body))
