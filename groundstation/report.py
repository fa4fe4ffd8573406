"""`sitl-iasmc report FLIGHT.tlog --out DIR`: the flight record, metrics and figures from a tlog alone.

Reads any .tlog (ours or MAVProxy's; link/tlog.py), turns the vehicle's and the controller's
DEBUG_FLOAT_ARRAYs into record rows by their layouts (layout.py), joins them on their sample time, and
computes the same metrics and figures as a live run. Values crossed the wire as float32, so they match the live run's metrics within
float32 rounding.

A tlog may hold several flights (the ground station appends to it; a vehicle restarted starts its sample
time again): each side's sample time going back starts the next one. `report` takes the last unless told
`flight=N` (1-based), and says how many there are. It also says when the flight in the log is not whole:
no end of flight from the vehicle (its `SIM COMPLETE`) and fewer samples than the flight's duration (the
log cut short, or recording stopped first), or a flight stopped before its end (`SIM STOPPED at ...`).
"""

from __future__ import annotations

import bisect
import json
import re
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from sitl_iasmc import layout, metrics
from sitl_iasmc.link import telemetry, tlog
from sitl_iasmc.record import FlightRecord, columns
from sitl_iasmc.runtime import SIM_COMPLETE, SIM_STOPPED, is_end_text

STATUSTEXT_CHARS = 50  # a STATUSTEXT's text: a longer scenario line was cut there
NEXT_FLIGHT_BACK_US = 500_000  # a sample time this far back (or back to 0) starts the next flight


class ReportError(ValueError):
    pass


@dataclass
class TlogFlight:
    """One flight of a tlog: each side's rows by sample time (us), what its STATUSTEXTs said, and the
    vehicle's end-of-flight text if one was recorded."""

    number: int  # 1-based, in file order
    vehicle: dict[int, tuple]
    controller: dict[int, tuple]
    meta: dict[str, str] = field(default_factory=dict)
    end: str | None = None

    @property
    def common(self) -> list[int]:
        return sorted(set(self.vehicle) & set(self.controller))

    def dt_s(self) -> float:
        """The control period: the scenario line's, else the samples' spacing (integer microseconds)."""
        if "dt" in self.meta:
            try:
                dt = float(self.meta["dt"])
                if dt > 0:
                    return dt
            except ValueError:
                pass
        common = self.common
        return float(np.median(np.diff(common))) * 1e-6 if len(common) > 1 else 0.005

    def duration_s(self) -> float:
        return len(self.common) * self.dt_s()

    def planned_s(self) -> float | None:
        """The flight's duration as the vehicle announced it (T=), if the scenario line kept it."""
        try:
            t = float(self.meta["T"])
        except (KeyError, ValueError):
            return None
        return t if t > 0 else None

    def describe(self) -> str:
        """`iasmc seed 1, 3.00 s`."""
        return f"{self.meta.get('controller', '?')} seed {self.meta.get('seed', '?')}, {self.duration_s():.2f} s"


def _fields(text: str) -> dict[str, str]:
    """A scenario line's fields; a line of the full 50 characters was cut there, so its last field may
    be cut short ('dt=0.00' of 'dt=0.005', 'seed=1' of 'seed=12'): that one is left out."""
    fields = telemetry.parse_scenario_text(text)
    if fields and len(text) >= STATUSTEXT_CHARS:
        fields.pop(next(reversed(fields)))
    return fields


class _Side:
    """One side's rows, split into flights where its sample time goes back; `starts` holds the index
    (among every row of the side, in file order) at which each flight begins."""

    def __init__(self) -> None:
        self.flights: list[dict[int, tuple]] = [{}]
        self.starts = [0]
        self.rows = 0

    def add(self, t: int, row: tuple) -> None:
        """Rows arrive in time order; a jump back to 0 (or by more than half a second, not a late
        datagram) is the next flight."""
        current = self.flights[-1]
        last = next(reversed(current)) if current else None
        if last is not None and t < last and (t == 0 or last - t > NEXT_FLIGHT_BACK_US):
            self.flights.append(current := {})
            self.starts.append(self.rows)
        current[t] = row
        self.rows += 1

    def flight_of(self, row: int) -> int:
        """The flight holding the side's row with this index (past the end: the last)."""
        return bisect.bisect_right(self.starts, max(0, min(row, self.rows - 1))) - 1


def _pair(vehicle: list[dict[int, tuple]], controller: list[dict[int, tuple]]) -> list[int | None]:
    """For each vehicle flight, in order, the controller flight that shares the most sample times with
    it (the earliest of equals, never one before the previous pair's), or None."""
    pairs: list[int | None] = []
    after = 0
    for v in vehicle:
        keys = set(v)
        best, shared = None, 0
        for j in range(after, len(controller)):
            n = len(keys.intersection(controller[j]))
            if n > shared:
                best, shared = j, n
        pairs.append(best)
        if best is not None:
            after = best + 1
    return pairs


def flights_in(path: str | Path) -> list[TlogFlight]:
    """Every flight of the tlog at `path` with samples of both sides, in file order."""
    path = Path(path)
    if not path.is_file():
        raise ReportError(f"{path}: no such file")
    vehicle, controller = _Side(), _Side()
    sides = {(layout.VEHICLE.name, layout.VEHICLE.array_id): (layout.VEHICLE, vehicle)}
    sides[(layout.CONTROLLER.name, layout.CONTROLLER.array_id)] = (layout.CONTROLLER, controller)
    texts: list[tuple[int, str]] = []  # (vehicle rows before it, text)
    for item in tlog.read(path):
        if isinstance(item, tlog.Text):
            texts.append((vehicle.rows, item.text))
        elif (side := sides.get((item.name, item.array_id))) is not None:
            lay, rows = side
            rows.add(item.time_usec, lay.row_from_telemetry(item.time_usec, item.data))
    pairs = _pair(vehicle.flights, controller.flights)
    metas: list[dict[str, str]] = [{} for _ in vehicle.flights]
    ends: list[str | None] = [None] * len(vehicle.flights)
    for before, text in texts:
        if is_end_text(text):  # sent after the flight's last sample: the flight so far
            ends[vehicle.flight_of(before - 1)] = text
        else:  # the vehicle's scenario line comes before its first sample; the controller's, during it
            metas[vehicle.flight_of(before)].update(_fields(text))
    out = []
    for i, v in enumerate(vehicle.flights):
        c = controller.flights[pairs[i]] if pairs[i] is not None else {}
        f = TlogFlight(len(out) + 1, v, c, metas[i], ends[i])
        if f.common:
            out.append(f)
    return out


def completeness(f: TlogFlight) -> str | None:
    """What is missing from the flight as the tlog holds it, in a line; None if it looks whole."""
    held, dt = f.duration_s(), f.dt_s()
    planned = f.planned_s()
    reaches = f.common[-1] * 1e-6 + dt
    if f.end is not None and f.end.startswith(SIM_STOPPED):
        m = re.search(r"at ([0-9.]+)\s*s", f.end)
        stopped = f" at {float(m.group(1)):g} s" if m else ""
        of = f" of a {planned:g} s flight" if planned else ""
        return f"the flight was stopped{stopped}{of}, before its end ('{f.end}'); the log holds {held:.2f} s of it"
    if f.end is not None and f.end.startswith(SIM_COMPLETE):
        if planned and reaches < planned - 1.5 * dt:
            return f"the log holds only {held:.2f} s of a {planned:g} s flight (samples missing before its end)"
        return None
    if planned:
        if reaches >= planned - 0.5 * dt:
            return None
        return f"the log ends early: it holds only {held:.2f} s of a {planned:g} s flight (cut short, or recording stopped first)"
    return (
        f"the log ends early: it holds only {held:.2f} s of the flight and not its end (no '{SIM_COMPLETE}' from "
        "the vehicle): cut short, or recording stopped first"
    )


@dataclass
class Selection:
    """The flight to report, how many the tlog holds, what to say about them, and what about it."""

    flight: TlogFlight
    flights: int
    notes: list[str]
    warnings: list[str]


def select(path: str | Path, flight: int | None = None) -> Selection:
    """The flight to report: the last unless `flight` (1-based)."""
    path = Path(path)
    found = flights_in(path)
    if not found:
        raise ReportError(f"{path}: no flight in it (no vehicle and controller telemetry at the same sample times)")
    n = len(found)
    if flight is not None and not 1 <= flight <= n:
        held = f"{n} flights: give 1 to {n}" if n > 1 else "1 flight: give 1, or no --flight"
        raise ReportError(f"--flight {flight}: {path} holds {held}")
    chosen = found[-1] if flight is None else found[flight - 1]
    notes = []
    if n > 1:
        which = f"flight {chosen.number}" + (", the last" if flight is None else "")
        listed = "; ".join(f"{f.number}: {f.describe()}" for f in found)
        notes.append(f"this tlog holds {n} flights; reporting {which} (use --flight N for another: {listed})")
    gap = completeness(chosen)
    return Selection(chosen, n, notes, [gap] if gap else [])


def record_of(f: TlogFlight) -> FlightRecord:
    common = f.common
    dt = f.dt_s()
    return FlightRecord.from_parts(
        columns([f.vehicle[k] for k in common], layout.VEHICLE.record_columns),
        columns([f.controller[k] for k in common], layout.CONTROLLER.record_columns),
        scenario=f.meta.get("scenario", "unknown"),
        controller=f.meta.get("controller", "unknown"),
        seed=int(f.meta["seed"]) if f.meta.get("seed", "").isdigit() else -1,
        mode="tlog",
        control_dt_s=dt,
        duration_s=len(common) * dt,
    )


def _say(sel: Selection) -> None:
    for line in sel.notes:
        print(f"report: {line}")
    for line in sel.warnings:
        print(f"report: warning: {line}", file=sys.stderr)


def record_from_tlog(path: str | Path, flight: int | None = None) -> FlightRecord:
    """The record of one flight of the tlog (the last unless `flight`, 1-based); says what `select` says."""
    sel = select(path, flight)
    _say(sel)
    return record_of(sel.flight)


def report(path: str | Path, out: Path, figures: bool = True, flight: int | None = None) -> dict:
    """metrics.json (and the figures) in `out` from the tlog at `path` (its last flight, or `flight`);
    metrics.json's `tlog` says which flight of how many, and what the log lacks of it."""
    sel = select(path, flight)
    _say(sel)
    rec = record_of(sel.flight)
    doc = metrics.document([metrics.run_metrics(rec)])
    doc["tlog"] = {"file": str(path), "flights": sel.flights, "flight": sel.flight.number, "warnings": sel.warnings}
    out.mkdir(parents=True, exist_ok=True)
    (out / "metrics.json").write_text(json.dumps(doc, indent=2) + "\n")
    if figures:
        from groundstation import figures as fig

        fig.flight_figures(rec, out)
        fig.ekf_figures(rec, out)
    return doc
