"""`sitl-iasmc run`: vehicle and controller as separate OS processes on free loopback ports.

Starts the controller, then the vehicle, waits for the scenario's end, and merges their flight records
into one, from which the same metrics and figures as `sim` are made. Ctrl-C, or a child that dies,
stops every child and says so.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sitl_iasmc import ctrlc, metrics
from sitl_iasmc.link.health import HEALTH_ENV
from sitl_iasmc.procutil import child_env
from sitl_iasmc.record import FlightRecord
from sitl_iasmc.samples import GYRO_RANGE_RAD_S


class RunError(RuntimeError):
    pass


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@dataclass
class Child:
    name: str
    proc: subprocess.Popen
    log_path: Path

    def tail(self, n: int = 15) -> str:
        try:
            return "\n".join(self.log_path.read_text(errors="replace").splitlines()[-n:])
        except OSError:
            return ""


def _spawn(name: str, args: list[str], out: Path) -> Child:
    log_path = out / f"{name}.log"
    fh = open(log_path, "w")  # noqa: SIM115 - closed with the process
    # one health port per container (link/health.py): run's own children must not all bind it; the
    # vehicle alone answers there (fly_two_processes), so a probe of `run` sees the vehicle's heartbeat
    env = {k: v for k, v in os.environ.items() if k != HEALTH_ENV}
    proc = subprocess.Popen(
        [sys.executable, "-m", "sitl_iasmc", *args],
        stdout=fh,
        stderr=subprocess.STDOUT,
        env=child_env(env),  # it dies with this process (no preexec_fn: that would lose a Ctrl-C)
        stdin=subprocess.DEVNULL,
        start_new_session=True,
    )
    return Child(name, proc, log_path)


def stop_all(children: list[Child], grace_s: float = 5.0) -> None:
    for c in children:
        if c.proc.poll() is None:
            c.proc.send_signal(signal.SIGTERM)
    deadline = time.monotonic() + grace_s
    for c in children:
        try:
            c.proc.wait(max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            c.proc.kill()
            c.proc.wait()


def fly_two_processes(
    common: list[str],
    controller: str,
    out: Path,
    realtime: bool,
    timeout_s: float,
    output: str = "motors",
    with_gcs: bool = True,
    faults: str | None = None,
) -> None:
    """Run one flight: controller and vehicle processes (and the ground station recording flight.tlog,
    unless with_gcs is False; and a fault relay between them, writing faults.json, given a fault
    spec); raises RunError if one fails."""
    out.mkdir(parents=True, exist_ok=True)
    port, gcs_port = free_udp_port(), free_udp_port()
    vehicle_port = port
    (out / "faults.json").unlink(missing_ok=True)  # a previous flight's
    gcs_url = f"udpout:127.0.0.1:{gcs_port}" if with_gcs else "none"
    key = common[common.index("--signing-key") + 1] if "--signing-key" in common else None
    children = []
    if with_gcs:
        children.append(
            _spawn(
                "gcs",
                ["gcs", "--listen", f"udpin:127.0.0.1:{gcs_port}", "--clients", "none", "--headless"]
                + ["--tlog", str(out / "flight.tlog")]
                + (["--signing-key", key] if key else []),
                out,
            )
        )
    ctl = _spawn(
        "controller",
        [
            "controller",
            *common,
            "--connect",
            f"udpin:127.0.0.1:{port}",
            "--gcs",
            gcs_url,
            "--controller",
            controller,
            "--output",
            output,
            "--out",
            str(out),
            "--no-summary",  # the records are merged here (merged_metrics), and run prints the results
        ],
        out,
    )
    if faults:
        vehicle_port = free_udp_port()
        children.append(
            _spawn(
                "faults",
                [
                    "faults",
                    "--listen",
                    f"udpin:127.0.0.1:{vehicle_port}",
                    "--forward",
                    f"udpout:127.0.0.1:{port}",
                    "--spec",
                    faults,
                    "--stats",
                    str(out / "faults.json"),
                ],
                out,
            )
        )
    veh = _spawn(
        "vehicle",
        [
            "vehicle",
            *common,
            "--offboard",
            f"udpout:127.0.0.1:{vehicle_port}",
            "--gcs",
            gcs_url,
            "--output",
            "motors" if output == "attitude-target" else output,
            "--out",
            str(out),
            "--realtime" if realtime else "--lockstep",
            "--health",
            os.environ.get(HEALTH_ENV) or "none",
        ],
        out,
    )
    children = [ctl, veh, *children]
    try:
        deadline = time.monotonic() + timeout_s
        ctl_gone_at = None
        while veh.proc.poll() is None:
            if ctl.proc.poll() is not None:
                # 0 after the vehicle's SIM COMPLETE is the normal end: give the vehicle time to write.
                ctl_gone_at = ctl_gone_at or time.monotonic()
                if ctl.proc.returncode != 0 or time.monotonic() - ctl_gone_at > 10.0:
                    raise RunError(f"the controller exited early (status {ctl.proc.returncode}):\n{ctl.tail()}")
            if time.monotonic() > deadline:
                raise RunError(f"the flight did not finish within {timeout_s:.0f} s:\n{veh.tail()}")
            time.sleep(0.05)
            ctrlc.check()  # a Ctrl-C swallowed while the children started (ctrlc.py)
        if veh.proc.returncode != 0:
            raise RunError(f"the vehicle exited with status {veh.proc.returncode}:\n{veh.tail()}")
        try:
            ctl.proc.wait(10.0)
        except subprocess.TimeoutExpired:
            pass
        time.sleep(0.2)  # the ground station's last datagrams
    finally:
        stop_all(children)


def merged_metrics(
    out: Path, params, controller: str, seed: int, mode: str, output: str = "motors"
) -> tuple[dict, FlightRecord]:
    """One RUN from the two processes' records, with every group `sim` has plus `link`.

    With `attitude-target` the vehicle's own rate loop made the torques: the controller's inner-loop
    internals (commanded torque, s, k) were never applied, so those metrics are null, not misleading."""
    veh = dict(np.load(out / "vehicle_record.npz"))
    ctl = dict(np.load(out / "controller_record.npz"))
    turnaround = ctl.pop("turnaround_us")
    rtt = ctl.pop("timesync_rtt_us", np.zeros(0))
    ctl_process = ctl.pop("process", None)
    ctl_counters = json.loads(str(ctl.pop("counters"))) if "counters" in ctl else None
    veh.pop("eta_d")
    vmetrics = json.loads((out / "metrics.json").read_text())["runs"][0]
    rec = FlightRecord.from_parts(
        veh,
        ctl,
        scenario=params.scenario.name,
        controller=controller,
        seed=seed,
        mode=mode,
        control_dt_s=params.scenario.control_dt_s,
        duration_s=len(veh["t_s"]) * params.scenario.control_dt_s,
    )
    run = flown_metrics(rec, output, vmetrics["timing"]["wall_s"], mode)
    link = dict(vmetrics.get("link", {}))
    if len(turnaround):
        link["turnaround_us_p50"] = float(np.percentile(turnaround, 50))
        link["turnaround_us_p99"] = float(np.percentile(turnaround, 99))
    if len(rtt):
        link["timesync_rtt_us_p50"] = float(np.percentile(rtt, 50))
    if ctl_counters is not None:
        link["controller"] = ctl_counters
    if (out / "faults.json").exists():
        link["faults"] = json.loads((out / "faults.json").read_text())
    run["link"] = link
    # how the flight went, as the vehicle flew it (the joined record may lack the last steps whose answers
    # were still on the wire when the vehicle stopped)
    run["flight"] = {**vmetrics.get("flight", {}), **flight_outcome(rec, params, output)}
    if "truth" in vmetrics:
        run["truth"] = vmetrics["truth"]  # what the vehicle flew with (the controller never saw it)
    run["processes"] = {"vehicle": vmetrics.get("process")}
    if ctl_process is not None:
        cpu_s, rss_mb, wall_s = (float(v) for v in ctl_process)
        run["processes"]["controller"] = {"cpu_s": cpu_s, "rss_mb": rss_mb, "wall_s": wall_s}
    return run, rec


# Under attitude-target the autopilot's own rate loop made the torques: these were never applied.
UNAPPLIED_TORQUE_KEYS = (
    "tv_nm_s",
    "hf_share_20hz",
    "saturated_fraction",
    "saturated_fraction_after_startup",
    "osc_peak_hz",
    "osc_peak_share",
)


def flown_metrics(rec: FlightRecord, output: str, wall_s: float | None, mode: str) -> dict:
    """run_metrics of a two-process flight; with `attitude-target` the controller's inner-loop internals
    (commanded torque, s, k) null: the vehicle's own rate loop flew."""
    run = metrics.run_metrics(rec, wall_s, mode)
    if output == "attitude-target":
        run["sliding"] = run["gains"] = None
        for key in UNAPPLIED_TORQUE_KEYS:
            run["torque"][key] = None
    return run


def flight_outcome(rec: FlightRecord, params, output: str) -> dict:
    """The `flight` group's diverged and loss-of-control keys of a two-process record."""
    rates = rec.rate_true
    lost = bool(len(rates)) and not (np.isfinite(rates).all() and np.abs(rates).max() <= GYRO_RANGE_RAD_S)
    lost_control = metrics.lost_control(rec, params.lost_control, lost, output != "attitude-target")
    return {"diverged": lost, **metrics.flight_keys(lost_control)}


def flown_by(controller: str, output: str) -> str:
    """What a results column is headed (upper-cased): the controller, or under attitude-target what
    really flew: its outer loop's rate setpoints, tracked by the vehicle's own PID rate loop."""
    return f"{controller} outer + vehicle PID rates" if output == "attitude-target" else controller


def two_sided_record(
    vehicle_rows: dict[int, tuple],
    controller_data: dict[str, np.ndarray],
    params,
    controller: str,
    output: str,
    wall_s: float,
) -> tuple[FlightRecord | None, dict | None]:
    """The controller's record joined with the vehicle's rows as they came over the wire (time_usec ->
    layout.VEHICLE row) at the steps both have, and its RUN (None, None if they share none)."""
    from sitl_iasmc.layout import VEHICLE
    from sitl_iasmc.record import columns

    ctl_usec = np.rint(controller_data["t_s"] * 1e6).astype(np.int64)
    keep = np.isin(ctl_usec, np.fromiter(vehicle_rows, dtype=np.int64, count=len(vehicle_rows)))
    if not keep.any():
        return None, None
    veh = columns([vehicle_rows[int(t)] for t in ctl_usec[keep]], VEHICLE.record_columns)
    ctl = {k: v[keep] for k, v in controller_data.items()}
    turnaround = ctl.pop("turnaround_us", np.zeros(0))
    dt = params.scenario.control_dt_s
    rec = FlightRecord.from_parts(
        veh,
        ctl,
        scenario=params.scenario.name,
        controller=controller,
        seed=params.scenario.seed,
        mode="bridge",
        control_dt_s=dt,
        duration_s=len(veh["t_s"]) * dt,
    )
    run = flown_metrics(rec, output, wall_s if wall_s > 0 else None, "bridge")
    run["flight"] = flight_outcome(rec, params, output)
    if len(turnaround):
        run["link"] = {
            "turnaround_us_p50": float(np.percentile(turnaround, 50)),
            "turnaround_us_p99": float(np.percentile(turnaround, 99)),
        }
    return rec, run


def print_results(console, run: dict, params, output: str, note: str = "") -> None:
    """One flight's results as `run` prints them: the table (its column headed by what flew), a loss of
    control, the paper's claims where they apply, the link's turnaround."""
    from sitl_iasmc import claims
    from sitl_iasmc.cli.flights import lost_control_line
    from sitl_iasmc.tables import claims_table, results_table

    shown = {**run, "controller": flown_by(run["controller"], output)}
    flight = run.get("flight") or {}
    if flight.get("diverged"):
        console.print(f"{shown['controller'].upper()}: the flight diverged")
    else:
        console.print(results_table([shown], params.scenario.name))
    if line := lost_control_line(shown["controller"], [shown]):
        console.print(line)
    if params.scenario.name == "paper-attitude":
        if params.scenario.duration_s < 12.0 or run["duration_s"] < 12.0 - 1e-9:
            console.print("claims: the paper's claims are checked on its full 12 s run only")
        elif output == "attitude-target":
            console.print("claims: not checked: with --output attitude-target the vehicle's own rate loop flew")
        elif not flight.get("diverged") and (rows := claims.check([run], params)):
            console.print(claims_table(rows))
    link = run.get("link") or {}
    if link:
        console.print(
            f"link: turnaround p50 {link['turnaround_us_p50']:.0f} us, p99 {link['turnaround_us_p99']:.0f} us"
            + (f"; {note}" if note else "")
        )
