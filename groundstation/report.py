"""`sitl-iasmc report FLIGHT.tlog --out DIR`: the flight record, metrics and figures from a tlog alone.

Reads any .tlog (ours or MAVProxy's; link/tlog.py), turns the vehicle's and the controller's
DEBUG_FLOAT_ARRAYs into record rows by their layouts (layout.py), joins them on their sample time, and
computes the same metrics and figures as a live run. Values crossed the wire as float32, so they match the live run's metrics within
float32 rounding.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from sitl_iasmc import layout, metrics
from sitl_iasmc.link import telemetry, tlog
from sitl_iasmc.record import FlightRecord, columns


class ReportError(ValueError):
    pass


def _add(flights: list[dict[int, tuple]], t: int, row: tuple) -> None:
    """Rows arrive in time order; a jump back to 0 (or by more than half a second, not a late
    datagram) is the next flight."""
    current = flights[-1]
    last = next(reversed(current)) if current else None
    if last is not None and t < last and (t == 0 or last - t > 500_000):
        flights.append(current := {})
    current[t] = row


def record_from_tlog(path: str | Path) -> FlightRecord:
    path = Path(path)
    if not path.is_file():
        raise ReportError(f"{path}: no such file")
    # one dict per flight and side: a tlog appended to by several flights (the ground station opens it
    # for appending) holds several; each side's sample time going back starts its next flight
    vehicle: list[dict[int, tuple]] = [{}]
    controller: list[dict[int, tuple]] = [{}]
    sides = {
        (lay.name, lay.array_id): (lay, rows)
        for lay, rows in ((layout.VEHICLE, vehicle), (layout.CONTROLLER, controller))
    }
    meta: dict[str, str] = {}
    for item in tlog.read(path):
        if isinstance(item, tlog.Text):
            meta.update(telemetry.parse_scenario_text(item.text))
        elif (side := sides.get((item.name, item.array_id))) is not None:
            lay, rows = side
            _add(rows, item.time_usec, lay.row_from_telemetry(item.time_usec, item.data))
    flights = max(len(vehicle), len(controller))
    vehicle, controller = vehicle[-1], controller[-1]  # the last flight (its scenario text came last, too)
    common = sorted(set(vehicle) & set(controller))
    if not common:
        raise ReportError(f"{path}: no flight in it (no vehicle and controller telemetry at the same sample times)")
    t = np.array(common) * 1e-6
    dt = float(meta.get("dt", np.median(np.diff(t)) if len(t) > 1 else 0.005))
    if flights > 1:
        print(f"report: {path} holds {flights} flights; this is the last one")
    return FlightRecord.from_parts(
        columns([vehicle[k] for k in common], layout.VEHICLE.record_columns),
        columns([controller[k] for k in common], layout.CONTROLLER.record_columns),
        scenario=meta.get("scenario", "unknown"),
        controller=meta.get("controller", "unknown"),
        seed=int(meta.get("seed", -1)),
        mode="tlog",
        control_dt_s=dt,
        duration_s=len(common) * dt,
    )


def report(path: str | Path, out: Path, figures: bool = True) -> dict:
    """metrics.json (and the figures) in `out` from the tlog at `path`."""
    rec = record_from_tlog(path)
    run = metrics.run_metrics(rec)
    doc = metrics.document([run])
    out.mkdir(parents=True, exist_ok=True)
    (out / "metrics.json").write_text(json.dumps(doc, indent=2) + "\n")
    if figures:
        from groundstation import figures as fig

        fig.flight_figures(rec, out)
        fig.ekf_figures(rec, out)
    return doc
