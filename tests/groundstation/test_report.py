"""report from a tlog alone, without processes: real frames recorded by the ground station's TlogWriter."""

import json

import numpy as np
import pytest

from groundstation.report import ReportError, record_from_tlog, report
from groundstation.station import TlogWriter
from sitl_iasmc import layout, metrics
from sitl_iasmc.link import telemetry, tlog
from sitl_iasmc.link.mavlink import MAV
from sitl_iasmc.record import FlightRecord, columns
from tests.steps import flight_steps

STEPS = 700  # 3.5 s: every metric window has samples


def _record(path, steps=STEPS, seed=1, controller="iasmc", skip_controller=()):
    """Fly in-process and record what both processes would send the ground station, with other
    traffic between; returns the flight's own record (float64, as the processes record it)."""
    mav = MAV.MAVLink(None, 1, 1)
    w = TlogWriter(path)
    w.write(MAV.MAVLink_heartbeat_message(2, 12, 0, 0, 4, 3).pack(mav))
    w.write(MAV.MAVLink_statustext_message(6, telemetry.scenario_text(controller=controller).encode()).pack(mav))
    text = telemetry.scenario_text(scenario="paper-attitude", seed=seed, dt=0.005, T=steps * 0.005)
    w.write(MAV.MAVLink_statustext_message(6, text.encode()).pack(mav))
    vrows, crows = [], []
    for k, (ctl, veh) in enumerate(flight_steps(controller, steps, seed)):
        w.write(telemetry.message(layout.VEHICLE, *veh).pack(mav))
        vrows.append(layout.VEHICLE.record_row(*veh))
        if k not in skip_controller:
            w.write(telemetry.message(layout.CONTROLLER, *ctl).pack(mav))
            crows.append(layout.CONTROLLER.record_row(ctl[0]))
        if k % 50 == 0:
            w.write(MAV.MAVLink_debug_float_array_message(0, b"OTHER", 7, [1.0] * 58).pack(mav))
    w.close()
    return FlightRecord.from_parts(
        columns(vrows, layout.VEHICLE.record_columns),
        columns(crows, layout.CONTROLLER.record_columns),
        scenario="paper-attitude",
        controller=controller,
        seed=seed,
        mode="inprocess",
        control_dt_s=0.005,
        duration_s=steps * 0.005,
    )


def test_the_tlog_rebuilds_the_record_within_float32(tmp_path):
    live = _record(tmp_path / "f.tlog")
    rebuilt = record_from_tlog(tmp_path / "f.tlog")
    assert (rebuilt.scenario, rebuilt.controller, rebuilt.seed, rebuilt.mode) == ("paper-attitude", "iasmc", 1, "tlog")
    assert rebuilt.control_dt_s == 0.005 and rebuilt.duration_s == pytest.approx(STEPS * 0.005)
    assert set(rebuilt.data) == set(live.data)
    np.testing.assert_array_equal(rebuilt.t_s, live.t_s)  # time crosses the wire as integer microseconds
    for k, v in live.data.items():
        np.testing.assert_allclose(rebuilt.data[k], v, rtol=1e-6, atol=1e-30, err_msg=k)
    a, b = metrics.run_metrics(live), metrics.run_metrics(rebuilt)
    for group in ("angles", "torque", "ekf", "gyro_only", "gains"):
        for key, x in a[group].items():
            np.testing.assert_allclose(
                np.asarray(b[group][key], dtype=float), np.asarray(x, dtype=float), rtol=1e-4, atol=1e-6
            )


def test_report_writes_the_metrics(tmp_path):
    _record(tmp_path / "f.tlog", controller="smc")
    doc = report(tmp_path / "f.tlog", tmp_path / "rep", figures=False)  # (its figures: integration/test_station)
    run = doc["runs"][0]
    assert run["controller"] == "smc" and run["mode"] == "tlog"
    assert json.loads((tmp_path / "rep" / "metrics.json").read_text()) == json.loads(json.dumps(doc))


def test_samples_the_controller_never_answered_are_left_out(tmp_path):
    # the ground station has the rows of both sides only where both sent one
    _record(tmp_path / "f.tlog", steps=100, skip_controller={10, 11, 50})
    rec = record_from_tlog(tmp_path / "f.tlog")
    assert len(rec.t_s) == 97
    assert not np.isin(np.round(np.array([10, 11, 50]) * 0.005, 9), np.round(rec.t_s, 9)).any()


def test_an_appended_tlog_reports_its_last_flight(tmp_path, capsys):
    _record(tmp_path / "f.tlog", steps=200, seed=1)
    _record(tmp_path / "f.tlog", steps=150, seed=2)  # the ground station appends
    rec = record_from_tlog(tmp_path / "f.tlog")
    assert len(rec.t_s) == 150 and rec.seed == 2
    assert "holds 2 flights; this is the last one" in capsys.readouterr().out


def test_a_tlog_without_a_flight_or_no_file_is_a_clear_error(tmp_path):
    with pytest.raises(ReportError, match="no such file"):
        record_from_tlog(tmp_path / "missing.tlog")
    mav = MAV.MAVLink(None, 1, 1)
    w = TlogWriter(tmp_path / "idle.tlog")
    for _ in range(5):
        w.write(MAV.MAVLink_heartbeat_message(2, 12, 0, 0, 4, 3).pack(mav))
    w.close()
    with pytest.raises(ReportError, match="no flight in it"):
        record_from_tlog(tmp_path / "idle.tlog")
    assert list(tlog.read(tmp_path / "idle.tlog")) == []


def test_tlog_read_gives_plain_values_in_file_order(tmp_path):
    _record(tmp_path / "f.tlog", steps=3)
    items = list(tlog.read(tmp_path / "f.tlog"))
    assert [type(i).__name__ for i in items[:4]] == ["Text", "Text", "FloatArray", "FloatArray"]
    assert items[0].text.startswith("sitl-iasmc controller=iasmc")
    first = items[2]
    assert (first.name, first.array_id) == ("VEHICLE", 2) and len(first.data) == 58
    assert isinstance(first.time_usec, int) and all(isinstance(x, float) for x in first.data)
    assert sum(isinstance(i, tlog.FloatArray) and i.name == "OTHER" for i in items) == 1
