"""The parameters the vehicle exposes over MAVLink (component 1): COM_OF_LOSS_T and the ground-station
stream rates. A PARAM_SET takes effect at once.
"""

from __future__ import annotations

from sitl_iasmc.mavconst import (
    MAVLINK_MSG_ID_ATTITUDE,
    MAVLINK_MSG_ID_HIL_STATE_QUATERNION,
    MAVLINK_MSG_ID_LOCAL_POSITION_NED,
)
from sitl_iasmc.param_server import Param
from vehicle.streams import OFF, StreamRates

GCS_STREAM_PARAMS = {
    "SR_HIL_HZ": MAVLINK_MSG_ID_HIL_STATE_QUATERNION,
    "SR_ATT_HZ": MAVLINK_MSG_ID_ATTITUDE,
    "SR_POS_HZ": MAVLINK_MSG_ID_LOCAL_POSITION_NED,
}


def vehicle_params(autopilot, gcs_streams: StreamRates, stream_ids: dict[str, int] = GCS_STREAM_PARAMS) -> list[Param]:
    params = [
        Param(
            "COM_OF_LOSS_T",
            lambda: autopilot.offboard_loss_timeout_s,
            lambda v: setattr(autopilot, "offboard_loss_timeout_s", v),
            0.1,
            60.0,
            "offboard loss timeout (s)",
        )
    ]
    for name, msg_id in stream_ids.items():

        def get(msg_id=msg_id) -> float:
            iv = gcs_streams.interval_us[msg_id]
            return 0.0 if iv < 0 else round(1e6 / iv, 2)

        def put(v: float, msg_id=msg_id) -> None:
            gcs_streams.set(msg_id, OFF if v == 0 else int(round(1e6 / v)))

        params.append(Param(name, get, put, 0.0, 1000.0, "ground-station stream rate (Hz, 0 = off)"))
    return params
