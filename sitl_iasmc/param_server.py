"""The MAVLink parameter protocol, served by the controller and the vehicle: pure, on typed messages.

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

from sitl_iasmc.cadence import Budget
from sitl_iasmc.mavconst import MAV_SEVERITY_WARNING
from sitl_iasmc.messages import (
    ParamRequestList,
    ParamRequestRead,
    ParamSet,
    ParamValue,
    StatusText,
    addressed_to,
)

NAME_MAX = 16
REFUSALS_TOLD_PER_S = 5


@dataclass(frozen=True)
class Param:
    name: str
    get: Callable[[], float]
    set: Callable[[float], None]
    lo: float
    hi: float
    doc: str = ""

    def __post_init__(self):
        if len(self.name) > NAME_MAX:
            raise ValueError(f"parameter name {self.name!r} is longer than {NAME_MAX} characters")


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


class ParamServer:
    def __init__(self, params: list[Param], sysid: int, compid: int):
        self.params = params
        self.by_name = {p.name: p for p in params}
        if len(self.by_name) != len(params):
            raise ValueError("duplicate parameter names")
        self._index = {p.name: i for i, p in enumerate(params)}
        self.sysid, self.compid = sysid, compid
        self.rejected_sets = 0
        self.applied_sets = 0
        self.not_for_us = 0  # parameter messages addressed to another component (normal on a shared link)
        self._told = Budget(REFUSALS_TOLD_PER_S, 1.0)

    def _value(self, p: Param) -> ParamValue:
        return ParamValue(p.name, float(p.get()), len(self.params), self._index[p.name])

    def handle(self, req, now_s: float) -> list:
        """The answers to one parameter request ([] for anything else): PARAM_VALUEs, and a STATUSTEXT
        when a set is refused (within the budget)."""
        if not isinstance(req, ParamRequestList | ParamRequestRead | ParamSet):
            return []
        if not addressed_to(req.target, self.sysid, self.compid):
            self.not_for_us += 1
            return []
        if isinstance(req, ParamRequestList):
            return [self._value(p) for p in self.params]
        if isinstance(req, ParamRequestRead):
            if req.name:
                p = self.by_name.get(req.name)
            else:
                p = self.params[req.index] if 0 <= req.index < len(self.params) else None
            return [self._value(p)] if p else []
        p = self.by_name.get(req.name)
        if p is None:
            return self._refuse([], f"PARAM_SET {req.name}: no such parameter", now_s)
        value = float(req.value)
        if not math.isfinite(value) or not p.lo <= value <= p.hi:
            why = "not finite" if not math.isfinite(value) else f"range {p.lo:g}..{p.hi:g}"
            return self._refuse([self._value(p)], f"{req.name} {value:g} refused: {why}", now_s)
        try:
            p.set(value)
        except ValueError as exc:  # the gains API's own check (params.ParamError), e.g. k_init above k_max
            return self._refuse([self._value(p)], f"{req.name} {value:g} refused: {exc}", now_s)
        self.applied_sets += 1
        return [self._value(p)]

    def _refuse(self, replies: list, why: str, now_s: float) -> list:
        self.rejected_sets += 1
        return replies + ([StatusText(why, MAV_SEVERITY_WARNING)] if self._told.allow(now_s) else [])
