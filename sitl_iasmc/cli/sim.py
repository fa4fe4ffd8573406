"""`sitl-iasmc sim`: fly a scenario in one process (no sockets), on the scalar or the fleet engine."""

from __future__ import annotations

import argparse
import math
import sys
import time

from sitl_iasmc.cli import common, flights

ENGINES = ("auto", "scalar", "fleet")
# `auto` flies the fleet once a command asks for more simulated time than this (vehicle-seconds), and
# the scalar engine below it (measured: see the README's fleet section). The first fleet run on a
# machine compiles the kernel first, which moves the break-even point up.
FLEET_FROM_VEHICLE_S = {"compiled": 60.0, "cold": 400.0}


def register(sub) -> None:
    p = sub.add_parser(
        "sim",
        help="fly a scenario in one process (no sockets); metrics, figures, table",
        description="Fly a scenario in-process and write metrics.json, params.json, figures and a table. "
        "Many seeds fly on the fleet engine (thousands of vehicles at once, each exactly its scalar flight).",
    )
    common.add_param_args(p)
    flights.add_flight_args(p, "every controller")
    p.add_argument(
        "--engine",
        choices=ENGINES,
        default="auto",
        help="scalar: one flight at a time; fleet: all at once, compiled (numba); auto: the fleet when the "
        f"flights add up to {FLEET_FROM_VEHICLE_S['compiled']:g} simulated seconds or more (default)",
    )
    p.add_argument("--records", action="store_true", help="write every flight's per-step record to records/")
    p.add_argument(
        "--threads",
        type=_threads,
        metavar="N",
        help="the fleet engine's threads, each flying a part of the fleet (default: one per usable core); "
        "the numbers are the same bits for any N",
    )
    flights.add_out_args(p, "out/sim-SCENARIO")
    p.set_defaults(func=run, stop_on_sigterm=True)


def _threads(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1 (got {text!r})") from None
    if n < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1 (got {n})")
    return n


def choose_engine(asked: str, vehicle_s: float, controllers: tuple[str, ...] = ()) -> str:
    if asked != "auto":
        return asked
    from sitl_iasmc.fleet.cache import compiled_before

    compiled = compiled_before(controllers)
    return "fleet" if vehicle_s >= FLEET_FROM_VEHICLE_S["compiled" if compiled else "cold"] else "scalar"


def run(args: argparse.Namespace) -> int:
    batch = flights.Flights(args, common.load(args), "sim")
    console = common.console()
    controllers = tuple(dict.fromkeys(c for c, _ in batch.jobs))
    engine = choose_engine(args.engine, len(batch.jobs) * batch.params.scenario.duration_s, controllers)
    fly = _fly_fleet if engine == "fleet" else _fly_scalar
    saved = fly(args, batch, console)
    try:
        batch.finish()
    except KeyboardInterrupt:
        raise common.Interrupted(batch.interrupted(len(batch.runs), _kept(saved))) from None
    batch.print_tables(console)
    batch.print_where(console)
    return 0


def _record_name(controller: str, seed: int) -> str:
    return f"records/{controller}_seed{seed}.npz"


def _records_kept(batch) -> int:
    """The flights' records the folder holds after a Ctrl-C (the last run's went before this one began):
    one closed just as it came is whole, and counts."""
    return sum((batch.out / _record_name(c, s)).is_file() for c, s in batch.jobs)


def _kept(saved: int) -> str:
    return f"{saved} flight record{'s' if saved != 1 else ''} in records/" if saved else ""


def _fly_scalar(args, batch, console) -> int:
    """Each flight streams its record (sitl_iasmc.sim.fly) into its metrics, into records/ when asked
    (written as it flies) and into memory only for the figures (each controller's first flight): a long
    flight runs in the memory of one chunk."""
    from rich.progress import Progress

    from sitl_iasmc import metrics
    from sitl_iasmc.record import FlightRecord, RecordWriter
    from sitl_iasmc.sim import flight_of, fly, record_meta
    from sitl_iasmc.truth import group as truth_group

    sc = batch.params.scenario
    saved, writer = 0, None
    steps = int(round(sc.duration_s / sc.control_dt_s))
    start = time.perf_counter()
    try:
        with Progress(console=console, transient=True, disable=len(batch.jobs) == 1) as progress:
            task = progress.add_task("flying", total=len(batch.jobs))
            for controller, seed in batch.jobs:
                progress.update(task, description=f"{controller} seed {seed}")
                acc = metrics.FlightMetrics(1, sc.control_dt_s, batch.params.lost_control)
                parts: list[dict] | None = [] if batch.wants_record(controller) else None
                if args.records:
                    name = _record_name(controller, seed)
                    batch.folder.claim(name)
                    writer = RecordWriter(batch.out / name)

                def sink(rows, acc=acc, parts=parts, writer=writer):
                    metrics.feed(acc, rows, rows["t_s"])
                    if parts is not None:
                        parts.append(rows)
                    if writer is not None:
                        writer.add(rows)

                flown = fly(batch.params, controller, seed, sink)
                meta = record_meta(batch.params, controller, seed)
                if writer is not None:
                    writer.close(FlightRecord(*meta).meta())
                    saved, writer = saved + 1, None
                run = metrics.run_of(acc, *meta, wall_s=flown.wall_s)
                lost = acc.lost_control(0, flown.steps if flown.diverged else None)
                run["flight"] = flight_of(flown.steps, flown.diverged, steps, lost)
                if flown.diverged:
                    run.update({g: None for g in metrics.GROUPS if g in run})
                if (drawn := truth_group(batch.params, seed)) is not None:
                    run["truth"] = drawn
                batch.add(run, FlightRecord.from_chunks(parts, *meta) if parts else None)
                progress.advance(task)
    except KeyboardInterrupt:
        if writer is not None:
            writer.abort()  # half a record is not one
        saved = _records_kept(batch) if args.records else 0
        done = max(saved, len(batch.runs))  # (a flight whose record was saved is flown)
        raise common.Interrupted(batch.interrupted(done, _kept(saved))) from None
    batch.timing = _timing("scalar", batch, time.perf_counter() - start)
    return saved


def _fly_fleet(args, batch, console) -> int:
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

    from sitl_iasmc.bench import cores
    from sitl_iasmc.fleet.cache import compiled_before

    if not compiled_before(tuple(dict.fromkeys(c for c, _ in batch.jobs))):
        print(
            "sitl-iasmc sim: compiling the fleet engine (once per install and version, about 10 s) ...", file=sys.stderr
        )
    start = time.perf_counter()
    from sitl_iasmc.fleet import Flight, fly
    from sitl_iasmc.record import FlightRecord, RecordWriters
    from sitl_iasmc.sim import record_meta

    jobs = [Flight(batch.params, controller, seed) for controller, seed in batch.jobs]
    firsts = {}
    for n, f in enumerate(jobs):  # the figures show each controller's first seed
        firsts.setdefault(f.controller, n)
    keep = [] if args.no_figures else sorted(firsts.values())
    writers = None
    if args.records:  # each record written as it flies, in a buffer of bounded size for all of them
        names = {n: _record_name(f.controller, int(f.seed)) for n, f in enumerate(jobs)}
        for name in names.values():
            batch.folder.claim(name)
        (batch.out / "records").mkdir(exist_ok=True)
        metas = {
            n: FlightRecord(*record_meta(batch.params, f.controller, int(f.seed))).meta() for n, f in enumerate(jobs)
        }
        writers = RecordWriters({n: batch.out / name for n, name in names.items()}, metas)
    threads = args.threads or cores()  # the cores this process may use (bench's own count)
    columns = [TextColumn("fleet"), BarColumn(), MofNCompleteColumn(), TextColumn("flights"), TimeRemainingColumn()]
    try:
        with Progress(*columns, console=console, transient=True, disable=len(jobs) < 50) as progress:
            task = progress.add_task("fleet", total=len(jobs))
            results = fly(
                jobs,
                records=keep,
                progress=lambda n: progress.advance(task, n),
                batch_vehicles=max(64, min(8192, math.ceil(len(jobs) / 10))),
                threads=threads,
                record_sink=writers,
            )
    except KeyboardInterrupt:
        if writers:
            writers.abort()  # the records not ended: half a record is not one
        saved = _records_kept(batch) if writers else 0
        raise common.Interrupted(batch.interrupted(saved, _kept(saved))) from None
    wall_s = time.perf_counter() - start
    saved = len(writers.saved) if writers else 0
    for n, r in enumerate(results):
        batch.add(r.run, r.record if n in firsts.values() else None)
    batch.timing = {**_timing("fleet", batch, wall_s), "threads": threads}
    return saved


def _timing(engine: str, batch, wall_s: float) -> dict:
    """metrics.json's timing of the whole command: what the engine did, wall clock included start-up."""
    sim_s = len(batch.jobs) * batch.params.scenario.duration_s
    return {
        "engine": engine,
        "flights": len(batch.jobs),
        "wall_s": wall_s,
        "vehicle_s_per_wall_s": sim_s / wall_s if wall_s > 0 else None,
        "flights_per_s": len(batch.jobs) / wall_s if wall_s > 0 else None,
    }
