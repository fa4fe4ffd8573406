"""Message stream rates per link, on simulation time, as MAV_CMD_SET_MESSAGE_INTERVAL sets them.

Each link (offboard, GCS) has its own table, like PX4's MAVLink instances: a command changes the rate
on the link it came from. Interval 0 restores the default, -1 stops the stream.
"""

from __future__ import annotations

OFF = -1


class StreamRates:
    def __init__(self, defaults_us: dict[int, int]):
        self.defaults_us = dict(defaults_us)
        self.interval_us = dict(defaults_us)
        self._next_us: dict[int, int] = {}

    def set(self, msg_id: int, interval_us: int) -> bool:
        """False if this link has no such stream."""
        if msg_id not in self.defaults_us:
            return False
        self.interval_us[msg_id] = (
            self.defaults_us[msg_id] if interval_us == 0 else (OFF if interval_us < 0 else interval_us)
        )
        self._next_us.pop(msg_id, None)
        return True

    def due(self, msg_id: int, t_usec: int) -> bool:
        """True once per interval of simulation time (never for a stopped or unknown stream)."""
        interval = self.interval_us.get(msg_id, OFF)
        if interval == OFF:
            return False
        if t_usec < self._next_us.get(msg_id, 0):
            return False
        self._next_us[msg_id] = t_usec + interval
        return True
