"""`sitl-iasmc sweep`: Monte Carlo over seeds and grids over parameters, on a Dask cluster (one of
this machine's cores per worker by default)."""

from __future__ import annotations

import argparse
import contextlib
import datetime
import json
import sys
import time
from importlib import metadata
from pathlib import Path
from typing import Any

from sitl_iasmc.cli import common
from sitl_iasmc.cli.outputs import (
    OUTPUT_LIST,
    OutputFolder,
    add_overwrite_arg,
    git_commit,
    kept_run,
    resumed,
    write_json,
)
from sitl_iasmc.params import ParamError

SWEEP_JSON = "sweep.json"
SCHEMA = "sitl-iasmc/sweep/1"


def register(sub) -> None:
    p = sub.add_parser(
        "sweep",
        help="Monte Carlo and parameter grids on Dask: results.parquet, summary, figures",
        description="Fly every grid point x controller x seed with the fleet engine in tasks on a Dask cluster "
        "(a local one of one worker per core unless --scheduler), and write results.parquet (one row per "
        "flight), sweep.json, summary.csv, figures and a table per grid point and controller.",
    )
    common.add_param_args(p)
    p.set_defaults(scenario=None)  # so that a --spec's scenario can apply; paper-attitude otherwise
    p.add_argument("--controller", metavar="NAME|all", help="inner rate loop, or all of them (default: iasmc)")
    p.add_argument("--seeds", type=int, metavar="N", help="fly N consecutive seeds from --seed (default: 1)")
    p.add_argument(
        "--grid",
        action="append",
        default=[],
        metavar="K=V1,V2,...",
        help="sweep a parameter over values (any key --set takes; K=[a,b,c];[d,e,f] for per-axis values); "
        "several --grid make the full product",
    )
    p.add_argument("--spec", metavar="FILE", help="TOML file with the grid, seeds, controllers and fixed overrides")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, metavar="N", help=common.WORKERS_HELP)
    where.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="fly on a running Dask cluster instead")
    p.add_argument(
        "--chunk",
        type=int,
        metavar="N",
        help="flights per task, in whole blocks of 16 (default: tasks of about 1-4 s, 4 per worker)",
    )
    p.add_argument("--out", metavar="DIR", help="output folder (default: out/sweep-SCENARIO)")
    p.add_argument("--resume", action="store_true", help="fly only what an interrupted sweep into --out left")
    add_overwrite_arg(p)
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    p.set_defaults(func=run, stop_on_sigterm=True)


def resolve(args: argparse.Namespace):
    """The Spec of the flags and --spec file (flags win; --set adds to the file's [set]; a --grid key
    replaces the file's)."""
    from sitl_iasmc.sweep import spec as S

    doc: dict[str, Any] = S.read_spec_file(args.spec) if args.spec else {"set": [], "grid": []}
    src = f"--spec {args.spec}"
    axes = {a.key: a for a in doc["grid"]}
    for item in args.grid:
        a = S.cli_axis(item)
        if a.key in axes and axes[a.key].source.startswith("--grid"):
            raise ParamError(f"--grid {a.key} is given twice ({axes[a.key].source}, {a.source})")
        axes[a.key] = a
    controllers = S.controllers_of(
        args.controller or doc.get("controllers", "iasmc"), "--controller" if args.controller else src
    )
    seeds = args.seeds if args.seeds is not None else doc.get("seeds", 1)
    return S.resolve(
        args.scenario or doc.get("scenario", "paper-attitude"),
        args.config or doc.get("config"),
        [*doc["set"], *args.overrides],
        list(axes.values()),
        controllers,
        args.seed if args.seed is not None else doc.get("seed"),
        seeds,
        "--seeds" if args.seeds is not None or "seeds" not in doc else f"{src}: seeds",
    )


def _versions() -> dict[str, str]:
    out = {"python": sys.version.split()[0]}
    for name in ("sitl-iasmc", "numpy", "numba", "scipy", "dask", "distributed", "pyarrow"):
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "?"
    return out


def _claim(out: Path, names: list[str]) -> None:
    """Add to the folder's list of what sitl-iasmc wrote there (outputs.OutputFolder.claim's format)."""
    with open(out / OUTPUT_LIST, "a") as fh:
        fh.writelines(f"{n}\n" for n in names)


def _folder(args: argparse.Namespace, spec) -> tuple[Path, dict[str, Any] | None]:
    """--out, made (a fresh sweep first removes the previous outputs); with --resume, the sweep.json
    there, which must describe the same sweep."""
    from sitl_iasmc.sweep.spec import difference

    path = Path(args.out or Path("out") / f"sweep-{spec.scenario}")
    if not args.resume:
        if not args.overwrite:
            kept_run(path, SWEEP_JSON, "sweep", spec.identity(), ("flown", "done"))
        return OutputFolder(path, overwrite=args.overwrite).path, None
    out, doc = resumed(path, SWEEP_JSON, "sweep", spec.identity(), difference)
    if "rows" not in doc.get("spec", {}) and spec.n_flights != spec.n_rows:
        # parts/ of a sitl-iasmc that flew every row numbered rows, not the flights they share now
        raise ParamError(
            f"--resume: {out} holds the parts of an older sitl-iasmc, which flew each of the {spec.n_rows} rows: "
            f"this one flies the {spec.n_flights} distinct flights; --overwrite starts it over"
        )
    return out, doc


def run(args: argparse.Namespace) -> int:
    for flag in ("chunk", "workers"):
        value = getattr(args, flag)
        if value is not None and value < 1:
            raise ParamError(f"--{flag} must be >= 1 (got {value})")
    common.check_scheduler(args.scheduler)
    spec = resolve(args)
    for line in spec.notes():
        print(f"sitl-iasmc: warning: {line}", file=sys.stderr)
    out, previous = _folder(args, spec)
    from sitl_iasmc.sweep.runner import Sweep

    sweep = Sweep(spec, out)
    _claim(out, [SWEEP_JSON, "parts/", "results.parquet", "summary.csv"])
    doc = previous or {
        "schema": SCHEMA,
        "tool": "sitl-iasmc",
        "spec": {**spec.describe(), "identity": spec.identity()},
        "runs": [],
    }
    commit, dirty = git_commit()
    this_run: dict[str, Any] = {
        "started": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "command": " ".join(["sitl-iasmc", *getattr(args, "argv", [])]),
        "versions": _versions(),
        "git_commit": commit,
        "git_dirty": dirty,
        "status": "running",
    }
    doc["runs"].append(this_run)
    console = common.console()
    todo = sweep.todo()
    total = spec.n_flights
    left = sum(len(b) for b in todo)
    if total != spec.n_rows:
        console.print(shared_line(spec))
    if args.resume:
        console.print(f"resume: {total - left} of {total} flights already in {out}; {left} to fly")
    start = time.perf_counter()
    try:
        if todo:
            _fly(args, sweep, todo, doc, this_run, console)
        else:
            this_run["status"] = "done"
    finally:
        this_run["wall_s"] = round(time.perf_counter() - start, 3)
        doc["wall_s"] = round(sum(r.get("wall_s", 0.0) for r in doc["runs"]), 3)
        doc["status"] = "flown" if this_run["status"] == "done" else this_run["status"]
        write_json(out / SWEEP_JSON, doc)
    _finish(args, sweep, doc, this_run, console, start)
    return 0


def shared_line(spec) -> str:
    """What a grid over some controllers' keys spares: the rows, and the distinct flights flown for them."""
    shared = [c for c in spec.controllers if len({spec.group(p.index, c) for p in spec.points}) < len(spec.points)]
    return (
        f"{spec.n_rows:,} rows ({len(spec.points)} grid points x {len(spec.controllers)} controllers x "
        f"{spec.n_seeds:,} seeds): {spec.n_flights:,} distinct flights to fly; the other "
        f"{spec.n_rows - spec.n_flights:,} rows share one (a swept key outside a controller's section changes "
        f"none of its flights: {', '.join(c.upper() for c in shared)})"
    )


def _fly(args, sweep, todo, doc, this_run, console) -> None:
    from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

    from sitl_iasmc.sweep import cluster, plan
    from sitl_iasmc.sweep.task import step_cost

    spec, out = sweep.spec, sweep.out
    total, left = spec.n_flights, sum(len(b) for b in todo)
    flown = diverged = lost = 0
    this_run["status"] = "interrupted"  # until it is not
    _warm(console, spec.controllers)
    try:
        work_s = None
        if not args.chunk or not cluster.dask_asked_for(args.workers, args.scheduler):
            # what a step of these flights costs here, measured on one short block: sizes the tasks, and
            # says whether the sweep is worth a cluster
            cost = step_cost(sweep.chunks(todo[:1], plan.BLOCK)[0], sweep.steps_per_flight())
            this_run["measured_step_us"] = round(cost * 1e6, 3)
            work_s = cost * left * sweep.steps_per_flight()
        with connected(args, console, work_s) as (client, workers):
            if args.chunk:
                chunk = args.chunk
            else:
                chunk = plan.default_chunk(left, sweep.steps_per_flight(), max(1, workers), cost)
            chunks = sweep.chunks(todo, chunk)
            this_run.update(workers=workers, scheduler=args.scheduler, chunk_flights=len(chunks[0].flights))
            if isinstance(client, cluster.InProcess):
                this_run["in_process_threads"] = client.threads
            this_run["tasks"] = len(chunks)
            write_json(out / SWEEP_JSON, doc)
            columns = (
                TextColumn("{task.description}"),
                BarColumn(),
                TextColumn("{task.completed:,.0f}/{task.total:,.0f} flights"),
                TextColumn("{task.fields[rate]} flights/s"),
                TextColumn("ETA"),
                TimeRemainingColumn(),
                TextColumn("lost control {task.fields[lost]} (diverged {task.fields[diverged]})"),
            )
            with Progress(*columns, console=console) as progress:
                bar = progress.add_task("sweep", total=total, completed=total - left, rate="-", lost=0, diverged=0)
                t0 = time.perf_counter()

                def done(_chunk, rows):
                    nonlocal flown, diverged, lost
                    lost_now, diverged_now = sweep.save(rows)
                    lost, diverged = lost + lost_now, diverged + diverged_now
                    flown += len(rows)
                    rate = flown / max(1e-9, time.perf_counter() - t0)
                    progress.update(bar, advance=len(rows), rate=f"{rate:,.0f}", lost=lost, diverged=diverged)

                cluster.fly(client, chunks, spec_token(doc), done)
        this_run["status"] = "done"
    except cluster.SweepError as exc:
        this_run["status"] = f"failed: {exc}"
        raise common.LinkSetupError(str(exc)) from None
    except KeyboardInterrupt:
        from sitl_iasmc.sweep import store

        # what is on disk: a Ctrl-C between a part's write and the count in done() must not say one less
        kept, n = len(store.done_flights(out)), len(_parts(out))
        again = common.resume_command(args, out)
        where = f"kept in {out}: {n} part{'s' if n != 1 else ''} in parts/ ({kept} flights)"
        if kept == total:
            told = f"after all {total} flights, before the results; {where}; `{again}` writes them"
        else:
            told = f"after {kept} of {total} flights; {where}; `{again}` flies the rest"
        raise common.Interrupted(told) from None
    finally:
        this_run["flown"] = flown
        this_run["lost_control"] = lost
        this_run["diverged"] = diverged


def _parts(out: Path) -> list[Path]:
    from sitl_iasmc.sweep import store

    return store.part_paths(out)


def spec_token(doc: dict[str, Any]) -> str:
    import hashlib

    return hashlib.sha256(json.dumps(doc["spec"]["identity"], sort_keys=True).encode()).hexdigest()[:12]


def _warm(console, controllers: tuple[str, ...] = ("iasmc",)) -> None:
    """Compile the fleet engine here, once, before any worker starts (else each would compile it); a
    controller numba cannot compile stops here, in one line."""
    from sitl_iasmc.fleet.cache import cache_dir, compiled_before
    from sitl_iasmc.sweep.task import warm_up

    if not compiled_before(controllers):
        console.print(
            "compiling the fleet engine (once per install and version, about 10 s; cached in "
            f"{cache_dir(controllers)}) ..."
        )
        warm_up(tuple(controllers))


@contextlib.contextmanager
def connected(args, console, work_s: float | None = None):
    """The Dask client of --workers / --scheduler, said where it runs and checked for its workers'
    versions: what sweep, tune and margins fly on; or this process, for `work_s` (one core's seconds
    of flying, measured) too short to pay for a cluster. Yields (client, workers)."""
    from sitl_iasmc.sweep import cluster

    with cluster.connect(args.workers, args.scheduler, work_s) as client:
        workers = cluster.worker_count(client)
        if isinstance(client, cluster.InProcess):
            console.print(
                f"flying in this process on {client.threads} thread{'s' if client.threads != 1 else ''}: about "
                f"{work_s:.1f} s of flying, less than a local Dask cluster takes to start and stop "
                "(--workers N or --scheduler ADDRESS for Dask)",
                highlight=False,
            )
            yield client, workers
            return
        where = args.scheduler or "a local cluster on 127.0.0.1"
        console.print(
            f"dask: {workers} worker{'s' if workers != 1 else ''} ({where}); dashboard {cluster.dashboard(client)}"
        )
        _check_versions(client)
        yield client, workers


def _check_versions(client) -> None:
    from sitl_iasmc import __version__
    from sitl_iasmc.sweep import cluster

    for worker, v in cluster.versions(client).items():
        if v != __version__:
            print(
                f"sitl-iasmc: warning: worker {worker} runs sitl-iasmc {v}, this client {__version__}", file=sys.stderr
            )


def _finish(args, sweep, doc, this_run, console, start) -> None:
    from sitl_iasmc.sweep import report

    spec, out = sweep.spec, sweep.out
    results, flights, summaries = sweep.finish()
    if not args.no_figures:
        from groundstation import sweep_figures

        before = {p.name for p in out.glob("*.png")}
        paths = sweep_figures.figures(spec, results, flights, summaries, out)
        _claim(out, sorted({p.name for p in paths} - before))
    this_run["wall_s"] = round(time.perf_counter() - start, 3)
    this_run["status"] = "done"
    doc["wall_s"] = round(sum(r.get("wall_s", 0.0) for r in doc["runs"]), 3)
    doc["status"] = "done"
    write_json(out / SWEEP_JSON, doc)
    for t in report.group_tables(spec, summaries):
        console.print(t)
    hidden = len(report.groups(spec, summaries)) - report.MAX_GROUP_TABLES
    if hidden > 0:
        console.print(f"({hidden} more grid points x controllers in {out / 'summary.csv'})")
    console.print(report.claims_table(spec, summaries))
    if spec.n_rows == spec.n_flights:
        held = f"{spec.n_rows:,} flights"
    else:
        held = (
            f"{spec.n_rows:,} rows, {spec.n_flights:,} distinct flights flown; rows of one flight share its flight_id"
        )
    console.print(f"results: {out / 'results.parquet'} ({held})   summary: {out / 'summary.csv'}")
