"""The INDI controller as a user of the installed package meets it: found by its entry point, listed by
`params`, flown by both engines (equal), by the two processes with a gain set live over MAVLink's
parameter protocol, by a sweep and by a tune. Run after `pip install examples/indi` (the project's own
suite installs it into a scratch folder and runs this file: tests/examples/test_examples.py)."""

from __future__ import annotations

import json
import subprocess
import sys
import time

import pytest

from sitl_iasmc.control import registry
from sitl_iasmc.control.pipeline import FlightController
from sitl_iasmc.fleet import Flight, fly
from sitl_iasmc.link import codec, wire
from sitl_iasmc.link.endpoint import Endpoint
from sitl_iasmc.mavconst import CONTROLLER_COMPID, MAV_AUTOPILOT_PX4, MAV_TYPE_QUADROTOR, VEHICLE_COMPID, VEHICLE_SYSID
from sitl_iasmc.messages import Heartbeat, ParamSet, ParamValue
from sitl_iasmc.metrics import run_metrics
from sitl_iasmc.orchestra import free_udp_port
from sitl_iasmc.params import load_params
from sitl_iasmc.sim import simulate
from vehicle.model import VehicleModel


def cli(*args: str, timeout: float = 600) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "sitl_iasmc", *args], capture_output=True, text=True, timeout=timeout)


def test_the_entry_point_registers_indi():
    spec = registry.get("indi")
    assert spec.source.startswith("entry point indi") and "indi" in registry.names()
    assert registry.names()[:4] == ("iasmc", "smc", "pid", "esmc")


def test_params_lists_its_keys_with_units_and_docs():
    r = cli("params", "indi", "--json")
    assert r.returncode == 0, r.stderr
    rows = {row["key"]: row for row in json.loads(r.stdout)}
    assert set(rows) == {"indi.rate_gain_per_s", "indi.filter_cutoff_hz", "indi.actuator_time_constant_s"}
    assert (
        rows["indi.rate_gain_per_s"]["unit"] == "1/s" and "angular acceleration" in rows["indi.rate_gain_per_s"]["doc"]
    )


def test_both_engines_fly_it_alike_and_it_tracks():
    params = load_params("paper-attitude", overrides=["scenario.duration_s=4"])
    record, _ = simulate(params, "indi", 3)
    scalar = run_metrics(record)
    fleet = fly([Flight(params, "indi", 3)])[0].run
    for group in ("angles", "torque", "ekf"):
        for key, v in scalar[group].items():
            a = v if isinstance(v, list) else [v]
            b = fleet[group][key] if isinstance(fleet[group][key], list) else [fleet[group][key]]
            for x, y in zip(a, b):
                if isinstance(x, float):
                    assert y == pytest.approx(x, rel=1e-9, abs=1e-12), (group, key)
                else:
                    assert y == x, (group, key)
    assert max(scalar["angles"]["rmse_after_2s_deg"]) < 0.5 and not fleet["flight"]["lost_control"]


def test_the_controller_process_takes_its_gain_live_over_the_parameter_protocol():
    params = load_params("paper-attitude", overrides=["scenario.duration_s=1"])
    reference = FlightController(params, "indi")
    port = free_udp_port()
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "sitl_iasmc",
            "controller",
            "--connect",
            f"udpin:127.0.0.1:{port}",
            "--gcs",
            "none",
            "--controller",
            "indi",
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.STDOUT,
    )
    try:
        ep = Endpoint(f"udpout:127.0.0.1:{port}", VEHICLE_SYSID, VEHICLE_COMPID)  # we are the vehicle
        ep.send(Heartbeat(MAV_TYPE_QUADROTOR, MAV_AUTOPILOT_PX4))
        vehicle = VehicleModel(params, params.scenario.seed)
        for k in range(60):
            if k == 20:
                ep.send(ParamSet("INDI_K_P", 40.0, (VEHICLE_SYSID, CONTROLLER_COMPID)))
                got = []
                for _ in range(100):
                    got = [m for m in ep.receive_typed(0.05) if isinstance(m, ParamValue) and m.name == "INDI_K_P"]
                    if got:
                        break
                assert got and got[-1].value == pytest.approx(40.0), got
                reference.set_gains("indi", rate_gain_per_s=(40.0, 28.0, 16.0))
            imu, attitude, _ = vehicle.sense()
            sample = [*([codec.attitude_to_msg(attitude)] if attitude is not None else []), codec.imu_to_msg(imu)]
            live = None
            deadline = time.monotonic() + 30
            while live is None and time.monotonic() < deadline:
                ep.send(*sample)
                for m in ep.receive(0.1):
                    if m.get_type() == "SET_ACTUATOR_CONTROL_TARGET" and m.time_usec == imu.time_usec:
                        live = wire.command(codec.msg_to_command(m))
            assert live is not None, f"no answer at step {k}"
            expected = wire.command(reference.step(wire.imu(imu), wire.attitude(attitude) if attitude else None))
            assert live.controls == expected.controls, k  # bit for bit, before and after the change
            vehicle.actuate(live)
            vehicle.advance()
    finally:
        proc.terminate()
        proc.wait(10)


def test_run_flies_it_through_the_two_processes(tmp_path):
    r = cli("run", "--controller", "indi", "--set", "scenario.duration_s=3", "--no-figures", "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    run = json.loads((tmp_path / "metrics.json").read_text())["runs"][0]
    assert run["controller"] == "indi" and run["flight"]["completed"]


def test_a_sweep_and_a_tune_fly_it(tmp_path):
    r = cli(
        "sweep",
        "--controller",
        "indi",
        "--seeds",
        "4",
        "--set",
        "scenario.duration_s=2",
        "--grid",
        "indi.rate_gain_per_s=20,30",
        "--workers",
        "1",
        "--no-figures",
        "--out",
        str(tmp_path / "s"),
    )
    assert r.returncode == 0, r.stderr
    assert "indi" in (tmp_path / "s" / "summary.csv").read_text()
    r = cli(
        "tune",
        "--controller",
        "indi",
        "--seeds",
        "2",
        "--budget",
        "24",
        "--validate-seeds",
        "4",
        "--set",
        "scenario.duration_s=4",
        "--workers",
        "1",
        "--no-figures",
        "--out",
        str(tmp_path / "t"),
    )
    assert r.returncode == 0, r.stderr
    doc = json.loads((tmp_path / "t" / "tune.json").read_text())
    assert [g["key"] for g in doc["spec"]["gains"]] == [
        "indi.rate_gain_per_s",
        "indi.filter_cutoff_hz",
        "indi.actuator_time_constant_s",
    ]
    assert doc["result"]["best"]["training"]["flights"] == 2 and (tmp_path / "t" / "best.toml").is_file()
