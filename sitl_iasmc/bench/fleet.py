"""`sitl-iasmc bench fleet`: the fleet engine against the scalar engine, on one core.

- rows: vehicle-seconds flown per wall-second by a fleet of N paper-attitude IASMC flights (12 s each,
  EKF in the loop), N = 1 .. 10,000, each in a fresh process (so its peak RSS is its own), kernel
  loaded before the clock starts;
- sim: `bench sim`'s figure (one scalar flight, vehicle-seconds per wall-second), measured before and
  after the rows, interleaved, so a busy machine shows as a spread rather than a wrong ratio;
- command: flights per second of `sitl-iasmc sim --engine fleet --seeds 3000` as a whole command
  (start-up, load and summary included) against `sim --engine scalar`;
- peer: crazyflow's rows (bench/peer.py) at the same sizes, each measured right after ours, on the same
  core, when crazyflow is importable (or `--peer-python` has it).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from typing import Any

HELP = "the fleet engine: vehicle-seconds per wall-second for 1 to 10,000 vehicles on one core, against bench sim"

ROW_CODE = """
import json, os, resource, sys, time
if hasattr(os, "sched_setaffinity"):
    os.sched_setaffinity(0, {int(sys.argv[3])})  # one core, the peer's
from sitl_iasmc.fleet import Flight, fly
from sitl_iasmc.params import load_params
n, repeat = int(sys.argv[1]), int(sys.argv[2])
p = load_params("paper-attitude")
fly([Flight(p, "iasmc", 1)])  # the compiled kernel loaded (or compiled) before the clock starts
walls = []
for r in range(repeat):
    flights = [Flight(p, "iasmc", 1 + r * n + s) for s in range(n)]
    t = time.perf_counter()
    fly(flights)
    walls.append(time.perf_counter() - t)
rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
print(json.dumps({"walls": walls, "rss_mb": rss}))
"""


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--sizes", default="1,10,100,1000,10000", metavar="N,...", help="fleet sizes (default: %(default)s)")
    p.add_argument(
        "--command-flights", type=int, default=3000, metavar="N", help="flights of the whole-command row (0: skip)"
    )
    p.add_argument(
        "--peer-python",
        metavar="PATH",
        help="an interpreter with crazyflow for the peer rows (default: this one, if it has crazyflow: the peer extra)",
    )
    p.add_argument("--no-peer", action="store_true", help="skip the peer rows")
    p.add_argument("--cpu", type=int, default=0, metavar="K", help="the core both fleets run on (default: %(default)s)")


def _row(n: int, cpu: int = 0) -> dict[str, Any]:
    repeat = 5 if n <= 10 else 3 if n <= 100 else 1
    out = subprocess.run(
        [sys.executable, "-c", ROW_CODE, str(n), str(repeat), str(cpu)], capture_output=True, text=True, check=True
    )
    r = json.loads(out.stdout.strip().splitlines()[-1])
    wall = statistics.median(r["walls"])
    return {"vehicles": n, "wall_s": wall, "vehicle_s_per_wall_s": n * 12.0 / wall, "rss_mb": r["rss_mb"]}


def _sim_vps(repeat: int) -> float:
    from sitl_iasmc.bench.sim import bench_sim

    return bench_sim(repeat)["realtime_factor"]  # one vehicle: simulated seconds per wall second


def _command(engine: str, flights: int) -> float:
    """Flights per second of the whole `sim` command."""
    with tempfile.TemporaryDirectory() as tmp:
        argv = [sys.executable, "-m", "sitl_iasmc", "sim", "--engine", engine, "--seeds", str(flights)]
        t = time.perf_counter()
        subprocess.run([*argv, "--no-figures", "--out", tmp], capture_output=True, check=True)
        return flights / (time.perf_counter() - t)


def run(args: argparse.Namespace) -> dict[str, Any]:
    from sitl_iasmc.bench import peer
    from sitl_iasmc.params import ParamError

    sizes = [int(s) for s in args.sizes.split(",") if s.strip()]
    cpu = getattr(args, "cpu", 0)
    if hasattr(os, "sched_getaffinity") and cpu not in os.sched_getaffinity(0):
        raise ParamError(f"--cpu {cpu}: not a core this process may use ({sorted(os.sched_getaffinity(0))})")
    interpreter = None if getattr(args, "no_peer", False) else peer.python(getattr(args, "peer_python", None))
    before = _sim_vps(getattr(args, "repeat", 3))
    rows, peers, peer_failed = [], [], None
    for n in sizes:  # interleaved: ours, then the peer's, at each size
        rows.append(_row(n, cpu))
        if interpreter and not peer_failed:
            try:
                peers += [peer.row(interpreter, n, integrator, cpu) for integrator in ("euler", "rk4")]
            except RuntimeError as exc:  # the peer's failure is a note, not the end of our numbers
                peer_failed = str(exc)
    after = _sim_vps(getattr(args, "repeat", 3))
    sim_vps = statistics.mean([before, after])
    best = max(rows, key=lambda r: r["vehicle_s_per_wall_s"]) if rows else None
    result: dict[str, Any] = {
        "scenario": "paper-attitude",
        "controller": "iasmc",
        "sim_vehicle_s_per_wall_s": sim_vps,
        "sim_spread": [before, after],
        "fleet": rows,
        "ratio": best["vehicle_s_per_wall_s"] / sim_vps if best else None,
        "cpu": cpu,
        "peer": peers,
    }
    if not interpreter or peer_failed:
        result["peer_skipped"] = peer_failed or (
            "--no-peer" if getattr(args, "no_peer", False) else f"{peer.NAME} is not importable here (the peer extra)"
        )
    if args.command_flights > 0:
        scalar = _command("scalar", 10)
        fleet = _command("fleet", args.command_flights)
        result["command"] = {
            "flights": args.command_flights,
            "fleet_flights_per_s": fleet,
            "scalar_flights_per_s": scalar,
            "ratio": fleet / scalar,
        }
    return result


def describe(r: dict[str, Any]) -> str:
    lines = [
        f"bench fleet: paper-attitude IASMC (12 s, EKF in the loop) on one core (cpu {r.get('cpu', 0)})",
        f"  scalar engine (bench sim): {r['sim_vehicle_s_per_wall_s']:.1f} vehicle-s per wall-s "
        f"(before {r['sim_spread'][0]:.1f}, after {r['sim_spread'][1]:.1f})",
    ]
    for row in r["fleet"]:
        lines.append(
            f"  fleet of {row['vehicles']:>6,}: {row['vehicle_s_per_wall_s']:>8,.0f} vehicle-s per wall-s "
            f"({row['vehicle_s_per_wall_s'] / r['sim_vehicle_s_per_wall_s']:.0f}x), peak RSS {row['rss_mb']:,.0f} MB"
        )
    ours = {row["vehicles"]: row["vehicle_s_per_wall_s"] for row in r["fleet"]}
    for row in r.get("peer", []):
        lines.append(
            f"  {row['peer']} {row['version']} ({row['integrator']}, float32, no sensors, estimator or disturbance), "
            f"{row['vehicles']:,}: {row['vehicle_s_per_wall_s']:,.0f} vehicle-s per wall-s; ours / its: "
            f"{ours[row['vehicles']] / row['vehicle_s_per_wall_s']:.2f}"
        )
    if r.get("peer_skipped"):
        lines.append(f"  peer rows: skipped ({r['peer_skipped']})")
    if r.get("ratio"):
        lines.append(f"  best fleet row / scalar: {r['ratio']:.0f}x")
    if "command" in r:
        c = r["command"]
        lines.append(
            f"  whole command, {c['flights']:,} flights: fleet {c['fleet_flights_per_s']:.1f} flights/s, scalar "
            f"{c['scalar_flights_per_s']:.2f} flights/s: {c['ratio']:.0f}x"
        )
    return "\n".join(lines)
