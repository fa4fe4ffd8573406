"""`sitl-iasmc bench fleet`: the fleet engine against the scalar engine, on one core.

- rows: vehicle-seconds flown per wall-second by a fleet of N paper-attitude IASMC flights (12 s each,
  EKF in the loop), N = 1 .. 10,000, each in a fresh process (so its peak RSS is its own), kernel
  loaded before the clock starts;
- sim: `bench sim`'s figure (one scalar flight, vehicle-seconds per wall-second), measured before and
  after the rows, interleaved, so a busy machine shows as a spread rather than a wrong ratio;
- command: flights per second of `sitl-iasmc sim --engine fleet --seeds 3000` as a whole command
  (start-up, load and summary included) against `sim --engine scalar`.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from typing import Any

HELP = "the fleet engine: vehicle-seconds per wall-second for 1 to 10,000 vehicles on one core, against bench sim"

ROW_CODE = """
import json, resource, sys, time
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


def _row(n: int) -> dict[str, Any]:
    repeat = 5 if n <= 10 else 3 if n <= 100 else 1
    out = subprocess.run(
        [sys.executable, "-c", ROW_CODE, str(n), str(repeat)], capture_output=True, text=True, check=True
    )
    r = json.loads(out.stdout.strip().splitlines()[-1])
    wall = statistics.median(r["walls"])
    return {"vehicles": n, "wall_s": wall, "vehicle_s_per_wall_s": n * 12.0 / wall, "rss_mb": r["rss_mb"]}


def _sim_vps() -> float:
    from sitl_iasmc.bench.sim import bench_sim

    return bench_sim(3)["realtime_factor"]  # one vehicle: simulated seconds per wall second


def _command(engine: str, flights: int) -> float:
    """Flights per second of the whole `sim` command."""
    with tempfile.TemporaryDirectory() as tmp:
        argv = [sys.executable, "-m", "sitl_iasmc", "sim", "--engine", engine, "--seeds", str(flights)]
        t = time.perf_counter()
        subprocess.run([*argv, "--no-figures", "--out", tmp], capture_output=True, check=True)
        return flights / (time.perf_counter() - t)


def run(args: argparse.Namespace) -> dict[str, Any]:
    sizes = [int(s) for s in args.sizes.split(",") if s.strip()]
    before = _sim_vps()
    rows = [_row(n) for n in sizes]
    after = _sim_vps()
    sim_vps = statistics.mean([before, after])
    best = max(rows, key=lambda r: r["vehicle_s_per_wall_s"]) if rows else None
    result: dict[str, Any] = {
        "scenario": "paper-attitude",
        "controller": "iasmc",
        "sim_vehicle_s_per_wall_s": sim_vps,
        "sim_spread": [before, after],
        "fleet": rows,
        "ratio": best["vehicle_s_per_wall_s"] / sim_vps if best else None,
    }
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
        "bench fleet: paper-attitude IASMC (12 s, EKF in the loop) on one core",
        f"  scalar engine (bench sim): {r['sim_vehicle_s_per_wall_s']:.1f} vehicle-s per wall-s "
        f"(before {r['sim_spread'][0]:.1f}, after {r['sim_spread'][1]:.1f})",
    ]
    for row in r["fleet"]:
        lines.append(
            f"  fleet of {row['vehicles']:>6,}: {row['vehicle_s_per_wall_s']:>8,.0f} vehicle-s per wall-s "
            f"({row['vehicle_s_per_wall_s'] / r['sim_vehicle_s_per_wall_s']:.0f}x), peak RSS {row['rss_mb']:,.0f} MB"
        )
    if r.get("ratio"):
        lines.append(f"  best fleet row / scalar: {r['ratio']:.0f}x")
    if "command" in r:
        c = r["command"]
        lines.append(
            f"  whole command, {c['flights']:,} flights: fleet {c['fleet_flights_per_s']:.1f} flights/s, scalar "
            f"{c['scalar_flights_per_s']:.2f} flights/s: {c['ratio']:.0f}x"
        )
    return "\n".join(lines)
