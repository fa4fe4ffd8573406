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
from sitl_iasmc.runtime import end_text
from tests.steps import flight_steps

STEPS = 700  # 3.5 s: every metric window has samples


def _record(path, steps=STEPS, seed=1, controller="iasmc", skip_controller=(), end=True, scenario="paper-attitude"):
    """Fly in-process and record what both processes would send the ground station, with other
    traffic between, and the vehicle's end of flight (`end`: True = completed, a float = stopped at that
    time, False = none); returns the flight's own record (float64, as the processes record it).
    `scenario` names the flight in the scenario line only (the line's length decides whether T fits)."""
    mav = MAV.MAVLink(None, 1, 1)
    w = TlogWriter(path)
    w.write(MAV.MAVLink_heartbeat_message(2, 12, 0, 0, 4, 3).pack(mav))
    w.write(MAV.MAVLink_statustext_message(6, telemetry.scenario_text(controller=controller).encode()).pack(mav))
    text = telemetry.scenario_text(scenario=scenario, seed=seed, dt=0.005, T=round(steps * 0.005, 6))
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
    if end is not False:  # the vehicle's last word, as vehicle/runner.py broadcasts it
        said = end_text(True, steps * 0.005) if end is True else end_text(False, end)
        w.write(MAV.MAVLink_statustext_message(6, said.encode()).pack(mav))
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


def test_an_appended_tlog_reports_its_last_flight_and_says_how_to_pick_another(tmp_path, capsys):
    _record(tmp_path / "f.tlog", steps=200, seed=1)
    _record(tmp_path / "f.tlog", steps=150, seed=2, controller="smc")  # the ground station appends
    rec = record_from_tlog(tmp_path / "f.tlog")
    assert len(rec.t_s) == 150 and (rec.seed, rec.controller) == (2, "smc")
    out = capsys.readouterr()
    assert out.out == (
        "report: this tlog holds 2 flights; reporting flight 2, the last (use --flight N for another: "
        "1: iasmc seed 1, 1.00 s; 2: smc seed 2, 0.75 s)\n"
    )
    assert out.err == ""  # both whole: no warning


def test_flight_n_picks_a_flight_with_its_own_scenario_line(tmp_path, capsys):
    live = _record(tmp_path / "f.tlog", steps=200, seed=1)
    _record(tmp_path / "f.tlog", steps=150, seed=2, controller="smc")
    rec = record_from_tlog(tmp_path / "f.tlog", flight=1)
    assert len(rec.t_s) == 200 and (rec.seed, rec.controller) == (1, "iasmc")  # not the later flight's line
    np.testing.assert_allclose(rec.eta_true, live.eta_true, rtol=1e-6, atol=1e-30)
    assert "reporting flight 1 (use --flight N" in capsys.readouterr().out
    doc = report(tmp_path / "f.tlog", tmp_path / "rep", figures=False, flight=1)
    assert doc["tlog"] == {"file": str(tmp_path / "f.tlog"), "flights": 2, "flight": 1, "warnings": []}
    assert doc["runs"][0]["seed"] == 1
    for bad in (0, 3, -1):
        with pytest.raises(ReportError) as err:
            record_from_tlog(tmp_path / "f.tlog", flight=bad)
        assert str(err.value) == f"--flight {bad}: {tmp_path / 'f.tlog'} holds 2 flights: give 1 to 2"


def test_a_vehicle_restarted_mid_flight_is_two_flights_and_the_cut_one_says_so(tmp_path, capsys):
    _record(tmp_path / "f.tlog", steps=300, seed=3, end=False)  # killed at 1.5 s: no end of flight
    _record(tmp_path / "f.tlog", steps=200, seed=4)
    assert len(record_from_tlog(tmp_path / "f.tlog", flight=2).t_s) == 200
    assert capsys.readouterr().err == ""
    rec = record_from_tlog(tmp_path / "f.tlog", flight=1)
    assert len(rec.t_s) == 300 and rec.seed == 3
    err = capsys.readouterr().err
    assert err == "report: warning: the log ends early: it holds only 1.50 s of the flight and not its end " + (
        "(no 'SIM COMPLETE' from the vehicle): cut short, or recording stopped first\n"
    )


def test_a_truncated_tlog_says_it_holds_only_part_of_the_flight(tmp_path, capsys):
    whole = tmp_path / "f.tlog"
    _record(whole, steps=STEPS)
    assert capsys.readouterr().err == ""
    record_from_tlog(whole)
    assert capsys.readouterr().err == ""  # a whole flight: nothing to say
    raw = whole.read_bytes()
    cut = tmp_path / "cut.tlog"
    cut.write_bytes(raw[: len(raw) // 10])  # the first 10 %: the last record cut mid-frame too
    rec = record_from_tlog(cut)
    held = rec.duration_s
    assert 0 < held < 0.15 * STEPS * 0.005
    err = capsys.readouterr().err.splitlines()
    assert err == [
        f"report: warning: the log ends early: it holds only {held:.2f} s of the flight and not its end (no "
        "'SIM COMPLETE' from the vehicle): cut short, or recording stopped first"
    ]
    doc = report(cut, tmp_path / "rep", figures=False)
    assert doc["tlog"]["warnings"] == [err[0].removeprefix("report: warning: ")]
    assert json.loads((tmp_path / "rep" / "metrics.json").read_text())["tlog"]["warnings"] == doc["tlog"]["warnings"]


def test_with_the_flights_duration_in_the_scenario_line_the_warning_names_it(tmp_path, capsys):
    # 'sitl-iasmc scenario=my-own seed=1 dt=0.005 T=3.5' fits in a STATUSTEXT's 50 characters (a shipped
    # scenario's name is too long for T to fit: then the vehicle's end of flight is what tells)
    whole = tmp_path / "f.tlog"
    _record(whole, steps=STEPS, scenario="my-own")
    raw = whole.read_bytes()
    (tmp_path / "cut.tlog").write_bytes(raw[: len(raw) // 10])
    rec = record_from_tlog(tmp_path / "cut.tlog")
    assert capsys.readouterr().err == (
        f"report: warning: the log ends early: it holds only {rec.duration_s:.2f} s of a 3.5 s flight "
        "(cut short, or recording stopped first)\n"
    )
    # without the vehicle's end of flight, but every sample to T: whole, nothing said
    _record(tmp_path / "noend.tlog", steps=STEPS, scenario="my-own", end=False)
    record_from_tlog(tmp_path / "noend.tlog")
    assert capsys.readouterr().err == ""


def test_a_flight_stopped_before_its_end_says_so(tmp_path, capsys):
    _record(tmp_path / "f.tlog", steps=240, end=1.2)  # Ctrl-C at 1.2 s: 'SIM STOPPED at 1.20s'
    record_from_tlog(tmp_path / "f.tlog")
    assert capsys.readouterr().err == (
        "report: warning: the flight was stopped at 1.2 s, before its end ('SIM STOPPED at 1.20s'); the log "
        "holds 1.20 s of it\n"
    )


def test_a_scenario_line_cut_at_50_characters_gives_no_cut_value(tmp_path):
    # 'sitl-iasmc scenario=paper-attitude seed=12 dt=0.005' is 51 characters: the line says 'dt=0.00'
    _record(tmp_path / "f.tlog", steps=100, seed=12)
    assert "dt=0.00" in [i.text for i in tlog.read(tmp_path / "f.tlog") if isinstance(i, tlog.Text)][1][-8:]
    rec = record_from_tlog(tmp_path / "f.tlog")
    assert rec.seed == 12 and rec.control_dt_s == 0.005 and rec.duration_s == pytest.approx(0.5)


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
