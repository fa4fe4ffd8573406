"""`sitl-iasmc bench sweep`: a sweep's flights per second at 1 worker and at every core, the scaling
efficiency, Dask's overhead over the fleet engine alone, and one whole `sitl-iasmc sweep` end to end.

The three in-process measurements are interleaved (fleet alone, 1 worker, all cores, again...) and
reported as medians and ratios: this machine's speed swings from minute to minute, the ratios less.
The clusters are started and their workers have loaded the fleet engine before any timing.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

HELP = "sweep flights/s at 1 worker and all cores, scaling efficiency, overhead over the fleet engine"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--sweep-flights",
        type=int,
        default=2000,
        metavar="N",
        help="bench sweep: flights per timed sweep (default: 2000)",
    )
    p.add_argument(
        "--sweep-repeat", type=int, default=3, metavar="N", help="bench sweep: interleaved repeats (default: 3)"
    )
    p.add_argument(
        "--sweep-end-to-end",
        type=int,
        default=10_000,
        metavar="N",
        help="bench sweep: flights of the whole-command run, start-up included (default: 10000; 0: skip)",
    )


def machine() -> dict[str, Any]:
    model = platform.processor() or "?"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    from sitl_iasmc.bench import load

    return {
        "cpu": model,
        **load(),
        "python": platform.python_version(),
        "host": platform.node(),
    }


def run(args: argparse.Namespace) -> dict[str, Any]:
    return bench_sweep(args.sweep_flights, max(1, args.sweep_repeat), args.sweep_end_to_end)


def _spec(n: int):
    from sitl_iasmc.sweep import spec as S

    return S.resolve("paper-attitude", None, [], [], ("iasmc",), 1, n)


def bench_sweep(n_flights: int, repeat: int, end_to_end: int) -> dict[str, Any]:
    from sitl_iasmc.sweep import cluster, plan
    from sitl_iasmc.sweep.runner import Sweep
    from sitl_iasmc.sweep.task import fly_chunk, warm_up

    where = machine()
    cores = where["cores"]  # (its load before this bench adds its own)
    spec = _spec(n_flights)
    warm_up()
    times: dict[str, list[float]] = {"fleet": [], "1": [], str(cores): []}
    cpu: dict[str, list[float]] = {k: [] for k in times}  # CPU seconds the flying took, all processes
    with tempfile.TemporaryDirectory() as tmp, cluster.connect(1) as one, cluster.connect(cores) as all_:
        clients = {"1": one, str(cores): all_}
        for c in clients.values():
            c.run(warm_up)  # every worker has the fleet engine loaded before timing
        for r in range(repeat):
            sweep = Sweep(spec, Path(tmp) / f"fleet{r}")
            chunks = sweep.chunks(sweep.todo(), plan.default_chunk(n_flights, sweep.steps_per_flight(), 1))
            t, c = time.perf_counter(), time.process_time()
            for ch in chunks:
                fly_chunk(ch)
            times["fleet"].append(time.perf_counter() - t)
            cpu["fleet"].append(time.process_time() - c)
            for name, client in clients.items():
                out = Path(tmp) / f"w{name}-{r}"
                out.mkdir()
                sweep = Sweep(spec, out)
                workers = cluster.worker_count(client)
                chunks = sweep.chunks(sweep.todo(), plan.default_chunk(n_flights, sweep.steps_per_flight(), workers))
                c = _cpu_s(client)
                t = time.perf_counter()
                cluster.fly(client, chunks, f"bench{r}", lambda _c, rows, s=sweep: s.save(rows))
                times[name].append(time.perf_counter() - t)
                cpu[name].append(_cpu_s(client) - c)
    med = {k: statistics.median(v) for k, v in times.items()}
    rate = {k: n_flights / v for k, v in med.items()}
    result: dict[str, Any] = {
        "machine": where,
        "scenario": "paper-attitude",
        "controller": "iasmc",
        "flights": n_flights,
        "repeats": repeat,
        "fleet_alone_flights_per_s": rate["fleet"],
        "sweep_1_worker_flights_per_s": rate["1"],
        "sweep_all_cores_flights_per_s": rate[str(cores)],
        "workers_all_cores": cores,
        "scaling_efficiency": rate[str(cores)] / (cores * rate["1"]),
        "overhead_1_worker": med["1"] / med["fleet"] - 1.0,
        # flights per CPU-second at all cores over that at 1 worker: what parallel flying costs in work,
        # whatever other jobs on the machine take from the wall clock
        "cpu_efficiency": (n_flights / statistics.median(cpu[str(cores)])) / (n_flights / statistics.median(cpu["1"])),
        "cpu_s": {k: [round(x, 3) for x in v] for k, v in cpu.items()},
        "wall_s": {k: [round(x, 3) for x in v] for k, v in times.items()},
    }
    if end_to_end > 0:
        result["end_to_end"] = _end_to_end(end_to_end)
    return result


def _worker_cpu_s() -> float:
    import resource

    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def _cpu_s(client) -> float:
    """CPU seconds used so far by every worker process of the cluster."""
    return sum(client.run(_worker_cpu_s).values())


def _end_to_end(n: int) -> dict[str, Any]:
    """The whole command as a user runs it (start-up, compile check, cluster, outputs; no figures)."""
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, "-m", "sitl_iasmc", "sweep", "--seeds", str(n), "--out", tmp, "--no-figures"]
        t = time.perf_counter()
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=3600)
        wall = time.perf_counter() - t
    return {
        "command": f"sitl-iasmc sweep --seeds {n} --no-figures",
        "flights": n,
        "ok": proc.returncode == 0,
        "wall_s": round(wall, 2),
        "flights_per_s": n / wall,
    }


def describe(s: dict[str, Any]) -> str:
    from sitl_iasmc.bench import load_text

    m = s["machine"]
    lines = [
        f"bench sweep: {s['flights']} {s['scenario']} {s['controller'].upper()} flights (12 s each), "
        f"median of {s['repeats']} interleaved runs",
        f"  machine: {m['cpu']}, {load_text(m)} at the start",
        f"  fleet engine alone, this process:  {s['fleet_alone_flights_per_s']:8.1f} flights/s",
        f"  sweep, 1 worker:                    {s['sweep_1_worker_flights_per_s']:8.1f} flights/s "
        f"(Dask overhead {100 * s['overhead_1_worker']:+.1f} %)",
        f"  sweep, {s['workers_all_cores']} workers:                   {s['sweep_all_cores_flights_per_s']:8.1f} flights/s "
        f"(scaling efficiency {s['scaling_efficiency']:.2f}; per CPU-second {s['cpu_efficiency']:.2f})",
    ]
    e = s.get("end_to_end")
    if e:
        state = "" if e["ok"] else " (FAILED)"
        lines.append(
            f"  end to end: `{e['command']}`: {e['wall_s']:.1f} s, {e['flights_per_s']:.1f} flights/s, start-up included{state}"
        )
    return "\n".join(lines)
