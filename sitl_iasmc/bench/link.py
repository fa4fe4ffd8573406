"""`sitl-iasmc bench link`: what the bridge costs, against the floor of pymavlink itself.

- floor: a raw round trip between two processes over loopback, HIGHRES_IMU out, parsed, a
  SET_ACTUATOR_CONTROL_TARGET back, parsed; no estimation, no control, no physics.
- lockstep: the real vehicle and controller processes flying paper-attitude (EKF + IASMC) in lockstep.
- realtime: the same at 200, 500 and 1000 Hz on the wall clock: controller turnaround (IMU datagram read
  to command sent), TIMESYNC round trip, deadline misses (an answer not there when the next step is
  due), CPU (over the process's whole life, start-up included) and peak RSS of each process.
Benchmarks print numbers; no test asserts them.
"""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any

HELP = "the two-process bridge"

from sitl_iasmc.link.floor import floor  # noqa: E402 - the raw pymavlink round trip lives in link/


def _fly(overrides: list[str], realtime: bool) -> dict[str, Any]:
    from sitl_iasmc.orchestra import fly_two_processes, merged_metrics
    from sitl_iasmc.params import load_params

    params = load_params("paper-attitude", overrides=overrides)
    argv = ["--scenario", "paper-attitude"] + [x for o in overrides for x in ("--set", o)]
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        # the bridge alone: no ground station competing for the 2 cores (README gives `run`'s own speed)
        fly_two_processes(argv, "iasmc", out, realtime, timeout_s=120 + 20 * params.scenario.duration_s, with_gcs=False)
        run, _ = merged_metrics(out, params, "iasmc", params.scenario.seed, "realtime" if realtime else "lockstep")
    return run


def lockstep() -> dict[str, Any]:
    run = _fly([], realtime=False)
    t = run["timing"]
    return {
        "steps": t["steps"],
        "wall_s": t["wall_s"],
        "steps_per_s": t["steps_per_s"],
        "realtime_factor": t["realtime_factor"],
        "turnaround_us_p50": run["link"]["turnaround_us_p50"],
        "turnaround_us_p99": run["link"]["turnaround_us_p99"],
    }


def realtime(rate_hz: int, seconds: float = 5.0) -> dict[str, Any]:
    dt = 1.0 / rate_hz
    run = _fly([f"scenario.control_dt_s={dt}", f"scenario.duration_s={seconds}"], realtime=True)
    steps = run["timing"]["steps"]
    link, procs = run["link"], run["processes"]
    return {
        "rate_hz": rate_hz,
        "turnaround_us_p50": link["turnaround_us_p50"],
        "turnaround_us_p99": link["turnaround_us_p99"],
        "timesync_rtt_us_p50": link.get("timesync_rtt_us_p50"),
        "deadline_misses": link["deadline_misses"],
        "deadline_miss_fraction": link["deadline_misses"] / steps if steps else None,
        "angle_rmse_after_2s_deg": run["angles"]["rmse_after_2s_deg"],
        "cpu_percent": {name: 100.0 * p["cpu_s"] / p["wall_s"] for name, p in procs.items() if p},
        "rss_mb": {name: p["rss_mb"] for name, p in procs.items() if p},
    }


def bench_link(floor_round_trips: int = 5000) -> dict[str, Any]:
    f = floor(floor_round_trips)
    lock = lockstep()
    rt = [realtime(hz) for hz in (200, 500, 1000)]
    return {
        "floor_steps_per_s": f["steps_per_s"],
        "lockstep_steps_per_s": lock["steps_per_s"],
        "ratio": lock["steps_per_s"] / f["steps_per_s"],
        "lockstep_realtime_factor": lock["realtime_factor"],
        "lockstep": lock,
        "realtime": rt,
    }


def run(args) -> dict[str, Any]:  # noqa: ARG001 - no flags of its own
    return bench_link()


def describe(r: dict[str, Any]) -> str:
    lines = [
        "bench link: vehicle and controller processes over UDP loopback",
        f"  floor (pymavlink round trip, no control): {r['floor_steps_per_s']:,.0f} round trips/s",
        f"  lockstep closed loop (EKF + IASMC + plant): {r['lockstep_steps_per_s']:,.0f} steps/s "
        f"= {100 * r['ratio']:.0f}% of the floor, {r['lockstep_realtime_factor']:.1f}x real time",
    ]
    for x in r["realtime"]:
        procs = ", ".join(f"{n} {x['cpu_percent'][n]:.0f}% CPU {x['rss_mb'][n]:.0f} MB" for n in x["cpu_percent"])
        lines.append(
            f"  real time {x['rate_hz']:>4} Hz: turnaround p50 {x['turnaround_us_p50']:.0f} us p99 {x['turnaround_us_p99']:.0f} us, "
            f"deadline misses {100 * x['deadline_miss_fraction']:.2f}%, {procs}"
        )
    return "\n".join(lines)
