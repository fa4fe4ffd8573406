"""The record and telemetry layouts come from one table per side (sitl_iasmc/layout.py): reversing
nothing but the tables' order, in every process of a `run` and in `report`, leaves the lockstep flight,
its tlog and its report in agreement."""

import json
import math
import os
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import pytest

from sitl_iasmc import layout
from sitl_iasmc.link import tlog

pytestmark = pytest.mark.timeout(300)

ROOT = Path(__file__).resolve().parents[2]
# every Python process started with this directory on PYTHONPATH loads it before anything else; `run`
# passes its environment on to the vehicle, controller and ground station it starts
REVERSE = """
from dataclasses import replace
from sitl_iasmc import layout
layout.CONTROLLER = replace(layout.CONTROLLER, signals=layout.CONTROLLER.signals[::-1])
layout.VEHICLE = replace(layout.VEHICLE, signals=layout.VEHICLE.signals[::-1])
"""
SHORT = ("--set", "scenario.duration_s=4")
GROUPS = ("angles", "rates", "torque", "sliding", "gains", "ekf", "gyro_only")


def _env(reversed_tables: bool) -> dict[str, str]:
    env = dict(os.environ)
    if reversed_tables:  # (cwd is the test's tmp_path)
        env["PYTHONPATH"] = os.pathsep.join([str(Path("site").resolve()), str(ROOT), env.get("PYTHONPATH", "")])
    return env


def cli(*args, reversed_tables: bool):
    return subprocess.run(
        [sys.executable, "-m", "sitl_iasmc", *args],
        capture_output=True,
        text=True,
        timeout=240,
        env=_env(reversed_tables),
    )


def _runs(path: Path) -> list[dict]:
    return json.loads((path / "metrics.json").read_text())["runs"]


def _close(a, b, path=""):
    if isinstance(a, dict):
        for k in a:
            _close(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, list):
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _close(x, y, f"{path}[{i}]")
    elif isinstance(a, float):
        assert math.isclose(a, b, rel_tol=1e-4, abs_tol=1e-6), (path, a, b)
    else:
        assert a == b, (path, a, b)


def test_reversed_tables_fly_record_send_and_report_the_same_flight(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "site").mkdir()
    (tmp_path / "site" / "sitecustomize.py").write_text(REVERSE)
    check = subprocess.run(
        [sys.executable, "-c", "from sitl_iasmc import layout; print(layout.VEHICLE.signals[0].name)"],
        capture_output=True,
        text=True,
        env=_env(True),
    )
    assert check.stdout.strip() == "rate_true", check.stderr  # the children really run the reversed table

    run = cli("run", "--out", "run", "--no-figures", *SHORT, reversed_tables=True)
    assert run.returncode == 0, run.stderr + run.stdout
    sim = cli("sim", "--out", "sim", "--no-figures", *SHORT, reversed_tables=False)
    assert sim.returncode == 0, sim.stderr
    live, ref = _runs(tmp_path / "run")[0], _runs(tmp_path / "sim")[0]
    assert live["mode"] == "lockstep" and live["timing"]["steps"] == 800
    for group in GROUPS:  # the records, joined by column name, are the in-process flight bit for bit
        assert live[group] == ref[group], group

    # the tlog carries the reversed wire order: the vehicle's applied thrust (~ m g) sits where the
    # reversed table puts it, and the normal table would read a gyro bias there
    flight = tmp_path / "run" / "flights" / "iasmc_seed1" / "flight.tlog"
    reversed_vehicle = replace(layout.VEHICLE, signals=layout.VEHICLE.signals[::-1])
    thrust_at = reversed_vehicle.offsets["thrust_applied"].start
    arrays = [m for m in tlog.read(flight) if isinstance(m, tlog.FloatArray) and m.name == "VEHICLE"]
    assert len(arrays) >= 800
    assert all(8.0 < m.data[thrust_at] < 12.0 for m in arrays)
    assert layout.VEHICLE.offsets["thrust_applied"].start != thrust_at

    rep = cli("report", str(flight), "--out", "rep", "--no-figures", reversed_tables=True)
    assert rep.returncode == 0, rep.stderr
    rebuilt = _runs(tmp_path / "rep")[0]
    assert rebuilt["duration_s"] == live["duration_s"]
    for group in GROUPS:  # float32 on the wire
        _close(live[group], rebuilt[group], group)

    # and the same tlog read with the normal tables is another flight: the test can tell
    wrong = cli("report", str(flight), "--out", "wrong", "--no-figures", reversed_tables=False)
    assert wrong.returncode == 0, wrong.stderr
    assert _runs(tmp_path / "wrong")[0]["angles"] != rebuilt["angles"]
