"""`sitl-iasmc param --connect URL list | get NAME | set NAME VALUE`: a small MAVLink parameter client.

It listens (or connects) like a ground station, finds the components that heartbeat to it, and talks
the parameter protocol to them: to every component found, or to `--target SYS:COMP`. When its udpin
port is held by another process (a running ground station on 14550), it goes through that ground
station's port for local clients instead (link/ports.py), so it can tune while the station records.
A name nobody has gets the close ones suggested, and the component that does have it named.
"""

from __future__ import annotations

import difflib
import sys
import time
from collections.abc import Callable

import numpy as np

from sitl_iasmc.link import ports
from sitl_iasmc.link.endpoint import Endpoint, PortInUse
from sitl_iasmc.mavconst import GCS_COMPID, GCS_SYSID, MAV_AUTOPILOT_INVALID, MAV_TYPE_GCS
from sitl_iasmc.messages import (
    Address,
    Heartbeat,
    ParamRequestList,
    ParamRequestRead,
    ParamSet,
    ParamValue,
    StatusText,
)

DISCOVER_S = 2.5
QUIET_S = 1.0
ANSWER_S = 1.0
HEARTBEAT = Heartbeat(MAV_TYPE_GCS, MAV_AUTOPILOT_INVALID)


class ParamClientError(RuntimeError):
    pass


def _say(line: str) -> None:
    print(f"sitl-iasmc param: {line}", file=sys.stderr)


def open_link(url: str, signing_key: bytes | None = None, say: Callable[[str], None] = _say) -> Endpoint:
    """The client's endpoint: url itself, or, when url is a udpin port another process holds, the
    ground station's local-client port beside it (said on stderr)."""
    try:
        return Endpoint(url, GCS_SYSID, GCS_COMPID, signing_key, link_id=6)
    except PortInUse as exc:
        via = ports.via_ground_station(url)
        if via is None:
            raise
        say(f"{exc.args[0]}: going through the ground station there ({via})")
        return Endpoint(via, GCS_SYSID, GCS_COMPID, signing_key, link_id=6)


class ParamClient:
    def __init__(
        self,
        url: str,
        target: Address | None = None,
        signing_key: bytes | None = None,
        say: Callable[[str], None] = _say,
    ):
        self.ep = open_link(url, signing_key, say)
        self.target = target
        self._found: list[Address] | None = None
        self._everyone = False  # _found holds every component, not only up to --target's

    def _pump(self, seconds: float) -> list:
        end = time.monotonic() + seconds
        got = []
        while time.monotonic() < end:
            got += self.ep.receive_typed(min(0.05, max(0.0, end - time.monotonic())))
        return got

    def discover(self, everyone: bool = False) -> list[Address]:
        """Every component heard heartbeating (not ground stations); an error if none. With --target it
        stops at the target's heartbeat, unless `everyone` (to say which other component has a name)."""
        if self._found is not None and (self._everyone or not everyone):
            return self._found
        found: set[Address] = set(self._found or ())
        start = last_beat = time.monotonic()
        self.ep.send(HEARTBEAT)
        # components heartbeat at 1 Hz: a little over a second hears each of them once
        while time.monotonic() < start + DISCOVER_S:
            if time.monotonic() - last_beat >= 0.5:
                self.ep.send(HEARTBEAT)
                last_beat = time.monotonic()
            for m in self._pump(0.1):
                if isinstance(m, Heartbeat) and m.mav_type != MAV_TYPE_GCS:
                    found.add(m.source)
            if self.target and self.target in found and not everyone:
                break
            if found and time.monotonic() > start + 1.2:
                break
        if not found:
            raise ParamClientError(f"no MAVLink component heard on {self.ep.url} within {DISCOVER_S} s")
        self._found, self._everyone = sorted(found), everyone or self.target is None
        return self._found

    def components(self) -> list[Address]:
        """The components to talk to: --target's, or every one heard."""
        found = self.discover()
        if self.target is None:
            return found
        if self.target not in found:
            raise ParamClientError(
                f"no heartbeat from {_name(self.target)} on {self.ep.url} within {DISCOVER_S} s"
                f" (heard: {', '.join(_name(c) for c in found)})"
            )
        return [self.target]

    def _list(self, comp: Address) -> dict[str, float]:
        self.ep.send(ParamRequestList(comp))
        values: dict[str, float] = {}
        count, last = None, time.monotonic()
        while time.monotonic() - last < QUIET_S and (count is None or len(values) < count):
            for m in self._pump(0.1):
                if isinstance(m, ParamValue) and m.source == comp:
                    values[m.name] = m.value
                    count, last = m.count, time.monotonic()
        return values

    def list(self) -> dict[Address, dict[str, float]]:
        out = {comp: values for comp in self.components() if (values := self._list(comp))}
        if not out:
            raise ParamClientError("no parameters answered PARAM_REQUEST_LIST")
        return out

    def _read(self, comps: list[Address], name: str) -> tuple[Address, float] | None:
        """The first of comps to answer a read of name (all asked at once), or None after ANSWER_S."""
        for comp in comps:
            self.ep.send(ParamRequestRead(name, -1, comp))
        end = time.monotonic() + ANSWER_S
        while comps and time.monotonic() < end:
            for m in self._pump(0.05):
                if isinstance(m, ParamValue) and m.name == name and m.source in comps:
                    return m.source, m.value
        return None

    def get(self, name: str) -> tuple[Address, float]:
        found = self._read(self.components(), name)
        if found is None:
            raise ParamClientError(self._missing(name))
        return found

    def _missing(self, name: str) -> str:
        """Why nobody answered name: which component has it (outside --target), or the close names."""
        asked = self.components()
        elsewhere = self._read([c for c in self.discover(everyone=True) if c not in asked], name)
        if elsewhere is not None:
            comp = elsewhere[0]
            return f"{_name(asked[0])} has no parameter {name!r}; {_name(comp)} has it (--target {_name(comp)})"
        names: dict[str, Address] = {}
        for comp in self.discover():
            for n in self._list(comp):
                names.setdefault(n, comp)
        nobody = (
            f"{_name(asked[0])} has no parameter {name!r}" if self.target else f"no component has a parameter {name!r}"
        )
        close = difflib.get_close_matches(name.upper(), names, n=3, cutoff=0.6)
        if not close:
            return nobody + ("" if names else " (none answered PARAM_REQUEST_LIST)")
        return f"{nobody}; close: " + ", ".join(f"{n} ({_name(names[n])})" for n in close)

    def set(self, name: str, value: float) -> tuple[Address, float, str | None]:
        """(component, value now, refusal reason or None)."""
        comp, _ = self.get(name)
        self.ep.send(ParamSet(name, value, comp))
        now_value, reason = None, None
        wanted = float(np.float32(value))  # what PARAM_VALUE carries when the set was applied
        end = time.monotonic() + ANSWER_S
        # an applied set is done at its PARAM_VALUE; a refused one waits (up to ANSWER_S) for its reason
        while time.monotonic() < end and reason is None and now_value != wanted:
            for m in self._pump(0.05):
                if isinstance(m, ParamValue) and m.name == name and m.source == comp:
                    now_value = m.value
                elif isinstance(m, StatusText) and name in m.text:
                    reason = m.text
        if now_value is None:
            raise ParamClientError(f"no PARAM_VALUE answered PARAM_SET {name}")
        return comp, now_value, reason


def _name(comp: Address) -> str:
    return f"{comp[0]}:{comp[1]}"
