"""`sitl-iasmc margins`: per controller, how far each plant-only perturbation (actuator delay, motor lag,
inertia up and down, gyro bias) can go before it loses control, found by bisection over fleet batches on
the sweep's Dask engine; margins.json, a table and a figure in --out."""

from __future__ import annotations

import argparse
import datetime
import math
import sys
import textwrap
import time
import uuid
from pathlib import Path
from typing import Any

from sitl_iasmc import __version__
from sitl_iasmc.cli import common
from sitl_iasmc.cli.outputs import OutputFolder, add_overwrite_arg, git_commit, same_run, write_json
from sitl_iasmc.params import ParamError

MARGINS_JSON = "margins.json"
SCHEMA = "sitl-iasmc/margins/1"
SEEDS = 20
BOUND = 2.0


def register(sub) -> None:
    from sitl_iasmc.margins.perturbations import PERTURBATIONS

    grid = "; ".join(
        f"{p.name} ({p.label}) to {p.shown(p.cap)} by {p.shown(p.resolution)} {p.shown_unit}"
        + (f" or {p.resolved_by} if coarser" if p.resolved_by else "")
        for p in PERTURBATIONS
    )
    p = sub.add_parser(
        "margins",
        help="stability margins: how much delay, motor lag, inertia error and gyro bias each controller takes",
        description="For each controller and each plant-only perturbation (truth.*: the vehicle changes, the "
        "controller keeps its nominal values), one at a time, the largest value at which no flight of the seeds "
        "lost control or diverged and the mean angle RMSE after 2 s stays within --bound x its nominal mean on "
        "every axis. Each is bracketed and bisected on a grid, every search's values of a round flown together "
        f"with the fleet engine on a Dask cluster. Perturbations: {grid}. Each margin says what limits it: "
        "(L) losing control, (B) the RMSE bound.",
    )
    common.add_param_args(p)
    p.add_argument("--controller", required=True, metavar="NAME|all", help="inner rate loop, or all of them")
    p.add_argument(
        "--seeds", type=int, default=SEEDS, metavar="N", help=f"seeds from --seed per value (default: {SEEDS})"
    )
    p.add_argument(
        "--bound",
        type=float,
        default=BOUND,
        metavar="X",
        help=f"mean RMSE allowed, as a multiple (> 1) of the nominal's, per axis (default: {BOUND:g})",
    )
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, metavar="N", help=common.WORKERS_HELP)
    where.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="fly on a running Dask cluster instead")
    p.add_argument("--out", metavar="DIR", help="output folder (default: out/margins)")
    add_overwrite_arg(p)
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figure")
    p.set_defaults(func=run, stop_on_sigterm=True)


def _versions() -> dict[str, str]:
    from importlib import metadata

    out = {"python": sys.version.split()[0]}
    for name in ("sitl-iasmc", "numpy", "numba", "dask", "distributed"):
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "?"
    return out


def resolve(args: argparse.Namespace):
    """The Margins of the flags, checked (nothing flies)."""
    from sitl_iasmc.margins.runner import Margins
    from sitl_iasmc.sweep.spec import controllers_of

    if args.workers is not None and args.workers < 1:
        raise ParamError(f"--workers must be >= 1 (got {args.workers})")
    if args.seeds < 1:
        raise ParamError(f"--seeds must be >= 1 (got {args.seeds})")
    if not (math.isfinite(args.bound) and args.bound > 1):
        raise ParamError(f"--bound must be > 1 (got {args.bound:g}): a multiple of the nominal RMSE")
    common.check_scheduler(args.scheduler)
    controllers = controllers_of(args.controller, "--controller")
    return Margins(args.scenario, args.config, args.overrides, controllers, args.seed, args.seeds, args.bound)


def document(args: argparse.Namespace, m) -> dict[str, Any]:
    commit, dirty = git_commit()
    return {
        "schema": SCHEMA,
        "tool": "sitl-iasmc",
        "version": __version__,
        "command": " ".join(["sitl-iasmc", *getattr(args, "argv", [])]),
        "started": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "git_commit": commit,
        "git_dirty": dirty,
        "versions": _versions(),
        "status": "running",
        "scenario": m.scenario,
        "config": m.config,
        "set": list(m.overrides),
        "controllers": list(m.controllers),
        "seeds": {"first": m.seeds.start, "count": len(m.seeds)},
        "bound": m.bound,
        "rule": "keeps control: no flight lost control (flight.lost_control) or diverged, and the mean over the "
        "seeds of angles.rmse_after_2s_deg within bound x the nominal's on every axis",
        "limited_by": {
            "lost_control": "at the next grid value some seed lost control or diverged",
            "rmse_bound": "at the next grid value none did, but the mean RMSE passed bound x the nominal's on an axis "
            "(bound_axes)",
            "cap": "kept control to the search's cap",
        },
        "plant": m.plant_notes(),
        "search": {"ladder": m.ladder, "per_round": m.per_round, "rounds": 0, "flights": 0},
        "perturbations": {p.name: p.describe() for p in m.perturbations},
        "margins": {},
    }


def run(args: argparse.Namespace) -> int:
    m = resolve(args)
    for line in common.load_warnings(m.base):
        print(f"sitl-iasmc: warning: {line}", file=sys.stderr)
    folder = OutputFolder(
        args.out or Path("out") / "margins",
        overwrite=args.overwrite,
        same=lambda f: same_run(f, getattr(args, "argv", []), None, MARGINS_JSON),
    )
    out = folder.path
    folder.claim(MARGINS_JSON)
    doc = document(args, m)
    console = common.console()
    start = time.perf_counter()

    def save(status: str) -> None:
        doc.update(status=status, wall_s=round(time.perf_counter() - start, 3), margins=m.describe())
        doc["search"].update(rounds=m.rounds, flights=m.flights)
        write_json(out / MARGINS_JSON, doc)

    save("running")
    for line in m.plant_notes():
        console.print(f"margins: {line}", highlight=False)
    console.print(
        f"margins: {len(m.controllers)} controller{'s' if len(m.controllers) != 1 else ''} x "
        f"{len(m.perturbations)} perturbations, {len(m.seeds)} seeds a value (seeds {m.seeds.start}-{m.seeds.stop - 1}), "
        f"bound {m.bound:g}x the nominal RMSE",
        highlight=False,
    )
    try:
        _fly(args, m, console, lambda: save("running"))
    except KeyboardInterrupt:
        save("interrupted")
        searching = sum(not t.search.done for t in m.targets if not m.nominal_lost(t.controller))
        raise common.Interrupted(
            f"after {m.rounds} round{'s' if m.rounds != 1 else ''} ({m.flights:,} flights); {out / MARGINS_JSON} "
            f"holds the brackets so far ({searching} of {len(m.targets)} searches unfinished); margins does not resume: run it again"
        ) from None
    except BaseException:
        save("failed")
        raise
    if not args.no_figures:
        from groundstation import margins_figures

        doc["margins"] = m.describe()
        path = out / margins_figures.FIGURE
        folder.claim(path.name)
        margins_figures.figure(doc, path)
    save("done")
    console.print(table(m))
    console.print(
        f"margins: {out / MARGINS_JSON} ({m.flights:,} flights in {m.rounds} rounds, "
        f"{time.perf_counter() - start:.1f} s)",
        highlight=False,
    )
    return 0


def _fly(args, m, console, after) -> None:
    from rich.progress import BarColumn, Progress, TextColumn

    from sitl_iasmc.cli.sweep import _warm, connected
    from sitl_iasmc.margins.runner import dask_fly
    from sitl_iasmc.sweep import cluster

    _warm(console, m.controllers)
    try:
        work_s = None if cluster.dask_asked_for(args.workers, args.scheduler) else _work_s(m)
        with connected(args, console, work_s) as (client, workers):
            columns = (
                TextColumn("{task.description}"),
                BarColumn(),
                TextColumn("{task.completed:,}/{task.total:,} flights"),
            )
            with Progress(*columns, console=console, transient=True) as progress:
                bar = progress.add_task("round 1", total=0)
                fly = dask_fly(client, workers, f"margins-{uuid.uuid4().hex[:12]}", lambda n: progress.advance(bar, n))
                t0 = [time.perf_counter()]

                def flying(flights):
                    progress.reset(bar, total=len(flights), description=f"round {m.rounds + 1}")
                    t0[0] = time.perf_counter()
                    return fly(flights)

                def done(rounds, flown):
                    dt = time.perf_counter() - t0[0]
                    left = sum(not t.search.done for t in m.targets if not m.nominal_lost(t.controller))
                    progress.console.print(
                        f"round {rounds}: {flown:,} flights in {dt:.1f} s ({flown / max(dt, 1e-9):,.0f} flights/s); "
                        f"{left} of {len(m.targets)} searches still narrowing",
                        highlight=False,
                    )
                    after()

                m.run(flying, done)
    except cluster.SweepError as exc:
        raise common.LinkSetupError(str(exc)) from None


def _work_s(m) -> float:
    """One core's seconds for the most the run can fly (the nominals and every search's values)."""
    from sitl_iasmc.sweep import batch

    return batch.work_s([(m.base, c, s) for c in m.controllers for s in m.seeds], m.most_flights())


MARKS = {"lost_control": "L", "rmse_bound": "B"}  # what limits a margin, as the table marks it


def cell(m, t) -> str:
    """A margin as the table shows it: the value and what limits it, '(L)' losing control or '(B)' the RMSE
    bound; '> cap' (or '< cap' searching down) if never lost."""
    p, s = t.perturbation, t.search
    if m.nominal_lost(t.controller):
        return "lost at nominal"
    if s.capped:
        return f"{'>' if s.direction > 0 else '<'} {p.shown(s.top)}"
    if not s.done:
        return f"{p.shown(s.margin)}..{p.shown(s.lost_at) if s.lost_at is not None else '?'}"
    limit = MARKS.get(t.limited_by(False) or "")
    return f"{p.shown(s.margin)} ({limit})" if limit else p.shown(s.margin)


def header(m, p) -> str:
    """A column's header: the name (narrow: the table fits 120 columns), the unit, and the nominal where the
    value is the key's own (the delay, the motor lag), so a margin is not read as the change."""
    text = "\n".join(textwrap.wrap(p.column, 5)) + f"\n[{p.shown_unit}]"
    if p.kind == "absolute":
        text += f"\nnominal {p.shown(p.nominal(m.base))}"
    return text


def grid_note(p) -> str:
    text = f"{p.column} {p.shown(p.resolution)} {p.shown_unit}"
    if p.resolved_by:
        text += f" (never finer than {p.resolved_by}: commands act at physics substeps)"
    return text


def table(m):
    from rich.markup import escape
    from rich.table import Table

    t = Table(
        title=f"{m.scenario}: margins, one perturbation at a time ({len(m.seeds)} seeds a value; bound "
        f"{m.bound:g}x nominal RMSE)",
        caption_justify="left",
        caption="the largest perturbation (smallest, for a scale searched down) with no flight lost or diverged and "
        "the mean RMSE after 2 s within the bound on every axis; what limits it, at the next grid value: (L) some "
        "seed lost control or diverged, (B) the mean RMSE beyond "
        f"{m.bound:g}x the nominal on some axis (margins.json: limited_by, bound_axes); '>'/'<': kept control to "
        "the search's cap. delay and motor tau are the vehicle's values (its nominal under the unit), not the change; "
        "J: the vehicle's inertia on roll+pitch or yaw, as a multiple of the controller's; gyro bias: added on all "
        "axes; the EKF estimates it; controllers share the estimator (so it measures the estimator as much as the "
        "controller). Resolution: " + ", ".join(grid_note(p) for p in m.perturbations),
    )
    t.add_column("controller", no_wrap=True)
    t.add_column(escape("nominal RMSE\nr p y [deg]"), no_wrap=True)
    for p in m.perturbations:
        t.add_column(escape(header(m, p)), justify="right")
    for c in m.controllers:
        n = m.nominal.get(c)
        rmse = " ".join(f"{x:.3f}" for x in n.rmse_deg) if n else "-"
        t.add_row(c, rmse, *(cell(m, m.target(c, p.name)) for p in m.perturbations))
    return t
