"""The MAVLink parameter protocol, served by the controller and the vehicle.

PARAM_REQUEST_LIST -> every PARAM_VALUE (with index and count); PARAM_REQUEST_READ (by name, or by
index when the name is empty) -> one PARAM_VALUE; PARAM_SET -> applied live if finite and in range,
answered with the new value; otherwise answered with the unchanged value and a STATUSTEXT saying why
(at most 5 such STATUSTEXTs a second: a flood of bad sets is answered and counted, not all told).
Names have at most 16 characters (the protocol's limit). All values are REAL32.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from sitl_iasmc.link.endpoint import Budget, statustext
from sitl_iasmc.link.mavlink import MAV

REAL32 = MAV.MAV_PARAM_TYPE_REAL32


@dataclass(frozen=True)
class Param:
    name: str
    get: Callable[[], float]
    set: Callable[[float], None]
    lo: float
    hi: float
    doc: str = ""

    def __post_init__(self):
        if len(self.name) > 16:
            raise ValueError(f"parameter name {self.name!r} is longer than 16 characters")


def tuple_param(
    name: str, obj, attr: str, index: int, lo: float, hi: float, doc: str = "", scale: float = 1.0
) -> Param:
    """A parameter that is one element of a 3-tuple attribute (shown as value * scale)."""

    def get() -> float:
        return getattr(obj, attr)[index] * scale

    def put(v: float) -> None:
        t = list(getattr(obj, attr))
        t[index] = v / scale
        setattr(obj, attr, tuple(t))

    return Param(name, get, put, lo, hi, doc)


def _name(raw) -> str:
    if isinstance(raw, bytes):
        raw = raw.decode(errors="replace")
    return raw.rstrip("\x00")


class ParamServer:
    def __init__(self, params: list[Param], sysid: int, compid: int):
        self.params = params
        self.by_name = {p.name: p for p in params}
        if len(self.by_name) != len(params):
            raise ValueError("duplicate parameter names")
        self.sysid, self.compid = sysid, compid
        self.rejected_sets = 0
        self.not_for_us = 0  # parameter messages addressed to another component (normal on a shared link)
        self._told = Budget(5, 1.0)

    def _value(self, p: Param):
        return MAV.MAVLink_param_value_message(
            p.name.encode(), float(p.get()), REAL32, len(self.params), self.params.index(p)
        )

    def _for_us(self, msg) -> bool:
        return msg.target_system in (self.sysid, 0) and msg.target_component in (self.compid, 0)

    def handle(self, msg) -> list:
        kind = msg.get_type()
        if kind not in ("PARAM_REQUEST_LIST", "PARAM_REQUEST_READ", "PARAM_SET"):
            return []
        if not self._for_us(msg):
            self.not_for_us += 1
            return []
        if kind == "PARAM_REQUEST_LIST":
            return [self._value(p) for p in self.params]
        name = _name(msg.param_id)
        if kind == "PARAM_REQUEST_READ":
            if name:
                p = self.by_name.get(name)
            else:
                p = self.params[msg.param_index] if 0 <= msg.param_index < len(self.params) else None
            return [self._value(p)] if p else []
        p = self.by_name.get(name)
        if p is None:
            return self._refuse([], f"PARAM_SET {name}: no such parameter")
        value = float(msg.param_value)
        if not math.isfinite(value) or not p.lo <= value <= p.hi:
            why = "not finite" if not math.isfinite(value) else f"range {p.lo:g}..{p.hi:g}"
            return self._refuse([self._value(p)], f"{name} {value:g} refused: {why}")
        p.set(value)
        return [self._value(p)]

    def _refuse(self, replies: list, why: str) -> list:
        self.rejected_sets += 1
        return replies + ([statustext(why, MAV.MAV_SEVERITY_WARNING)] if self._told.allow() else [])
