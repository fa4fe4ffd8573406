"""`sitl-iasmc sim`: fly a scenario in one process (no sockets)."""

from __future__ import annotations

import argparse

from sitl_iasmc.cli import common, flights


def register(sub) -> None:
    p = sub.add_parser(
        "sim",
        help="fly a scenario in one process (no sockets); metrics, figures, table",
        description="Fly a scenario in-process and write metrics.json, params.json, records/, figures and a table.",
    )
    common.add_param_args(p)
    flights.add_flight_args(p, "every controller")
    flights.add_out_args(p, "out/sim-SCENARIO")
    p.set_defaults(func=run, stop_on_sigterm=True)


def run(args: argparse.Namespace) -> int:
    from rich.progress import Progress

    from sitl_iasmc import metrics
    from sitl_iasmc.sim import simulate

    batch = flights.Flights(args, common.load(args), "sim")
    console = common.console()
    saved, writing = 0, None
    try:
        with Progress(console=console, transient=True, disable=len(batch.jobs) == 1) as progress:
            task = progress.add_task("flying", total=len(batch.jobs))
            for controller, seed in batch.jobs:
                progress.update(task, description=f"{controller} seed {seed}")
                record, wall_s = simulate(batch.params, controller, seed)
                name = f"records/{controller}_seed{seed}.npz"
                batch.folder.claim(name)
                writing = batch.out / name
                writing.parent.mkdir(exist_ok=True)
                record.save(writing)
                saved, writing = saved + 1, None
                batch.add(metrics.run_metrics(record, wall_s), record)
                progress.advance(task)
        batch.finish()
    except KeyboardInterrupt:
        if writing is not None:
            writing.unlink(missing_ok=True)  # half a record is not one
        kept = f"{saved} flight record{'s' if saved != 1 else ''} in records/" if saved else ""
        raise common.Interrupted(batch.interrupted(saved, kept)) from None
    batch.print_tables(console)
    batch.print_where(console)
    return 0
