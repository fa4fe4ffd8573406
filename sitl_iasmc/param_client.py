"""`sitl-iasmc param --connect URL list | get NAME | set NAME VALUE`: a small MAVLink parameter client.

It listens (or connects) like a ground station, finds the components that heartbeat to it, and talks
the parameter protocol to them: to every component found, or to `--target SYS:COMP`.
"""

from __future__ import annotations

import time

from sitl_iasmc.link.endpoint import Endpoint, heartbeat
from sitl_iasmc.link.mavlink import MAV

DISCOVER_S = 2.5
QUIET_S = 1.0


class ParamClientError(RuntimeError):
    pass


def _name(raw) -> str:
    return (raw.decode(errors="replace") if isinstance(raw, bytes) else raw).rstrip("\x00")


class ParamClient:
    def __init__(self, url: str, target: tuple[int, int] | None = None, signing_key: bytes | None = None):
        self.ep = Endpoint(url, 255, 190, signing_key, link_id=6)
        self.target = target
        self.backlog: list = []

    def _pump(self, seconds: float) -> list:
        end = time.monotonic() + seconds
        got = []
        while time.monotonic() < end:
            got += self.ep.receive(min(0.05, max(0.0, end - time.monotonic())))
        return got

    def components(self) -> list[tuple[int, int]]:
        """The components heard heartbeating (only --target's, if given); an error if none."""
        found: set[tuple[int, int]] = set()
        end = time.monotonic() + DISCOVER_S
        while time.monotonic() < end:
            self.ep.send(heartbeat(MAV.MAV_TYPE_GCS, MAV.MAV_AUTOPILOT_INVALID))
            for m in self._pump(0.5):
                if m.get_type() == "HEARTBEAT" and m.type != MAV.MAV_TYPE_GCS:
                    found.add((m.get_srcSystem(), m.get_srcComponent()))
            if self.target and self.target in found:
                return [self.target]
            if found and time.monotonic() > end - DISCOVER_S + 1.2:
                break
        if self.target:
            raise ParamClientError(
                f"no heartbeat from {self.target[0]}:{self.target[1]} on {self.ep.url} within {DISCOVER_S} s"
            )
        if not found:
            raise ParamClientError(f"no MAVLink component heard on {self.ep.url} within {DISCOVER_S} s")
        return sorted(found)

    def list(self) -> dict[tuple[int, int], dict[str, float]]:
        out: dict[tuple[int, int], dict[str, float]] = {}
        for comp in self.components():
            self.ep.send(MAV.MAVLink_param_request_list_message(*comp))
            values: dict[str, float] = {}
            count, last = None, time.monotonic()
            while time.monotonic() - last < QUIET_S and (count is None or len(values) < count):
                for m in self._pump(0.1):
                    if m.get_type() == "PARAM_VALUE" and (m.get_srcSystem(), m.get_srcComponent()) == comp:
                        values[_name(m.param_id)] = m.param_value
                        count, last = m.param_count, time.monotonic()
            if values:
                out[comp] = values
        if not out:
            raise ParamClientError("no parameters answered PARAM_REQUEST_LIST")
        return out

    def get(self, name: str) -> tuple[tuple[int, int], float]:
        for comp in self.components():
            self.ep.send(MAV.MAVLink_param_request_read_message(*comp, name.encode(), -1))
            for m in self._pump(1.0):
                if m.get_type() == "PARAM_VALUE" and _name(m.param_id) == name:
                    return (m.get_srcSystem(), m.get_srcComponent()), m.param_value
        raise ParamClientError(f"no component has a parameter {name!r}")

    def set(self, name: str, value: float) -> tuple[tuple[int, int], float, str | None]:
        """(component, value now, refusal reason or None)."""
        comp, _ = self.get(name)
        self.ep.send(MAV.MAVLink_param_set_message(*comp, name.encode(), value, MAV.MAV_PARAM_TYPE_REAL32))
        now_value, reason = None, None
        for m in self._pump(1.0):
            if m.get_type() == "PARAM_VALUE" and _name(m.param_id) == name:
                now_value = m.param_value
            elif m.get_type() == "STATUSTEXT" and name in m.text:
                reason = m.text
        if now_value is None:
            raise ParamClientError(f"no PARAM_VALUE answered PARAM_SET {name}")
        return comp, now_value, reason
