"""What `sim` and `run` share: the flights of --controller x --seeds, their --out folder, the files
written at the end (metrics.json, params.json, figures), the tables, and what an interruption kept."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from sitl_iasmc.cli.outputs import OutputFolder, add_overwrite_arg, figures, run_info, same_run, write_json
from sitl_iasmc.control import registry
from sitl_iasmc.params import ParamError, Params


def add_flight_args(p: argparse.ArgumentParser, all_flies: str) -> None:
    p.add_argument(
        "--controller",
        default="iasmc",
        type=registry.argument_or_all,
        metavar="NAME|all",
        help=f"inner rate loop: a controller's name ({', '.join(registry.names())}) or module.path:Name for one "
        f"on PYTHONPATH; `all` flies {all_flies} (every controller) on identical noise (default: iasmc)",
    )
    p.add_argument("--seeds", type=int, default=1, metavar="N", help="fly N consecutive seeds from --seed (default: 1)")


def add_out_args(p: argparse.ArgumentParser, out_default: str) -> None:
    p.add_argument(
        "--out",
        metavar="DIR",
        help=f"output folder (default: {out_default}); an earlier run's results there are kept: the same run finished "
        "does nothing, another is refused unless --overwrite",
    )
    add_overwrite_arg(p)
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")


def plan(args: argparse.Namespace, params: Params) -> list[tuple[str, int]]:
    """(controller, seed) of each flight, seed by seed: `all` flies every controller on each seed in turn."""
    if args.seeds < 1:
        raise ParamError(f"--seeds must be >= 1 (got {args.seeds})")
    controllers = list(registry.names()) if args.controller == "all" else [args.controller]
    first = params.scenario.seed
    return [(c, s) for s in range(first, first + args.seeds) for c in controllers]


def _warn_unflown_sections(config: str | None, flown: set[str]) -> None:
    """A --config with gains for a controller this command does not fly (a tune's best.toml for the SMC
    flown with the default IASMC) flies as if those gains were not there: say so."""
    if not config:
        return
    import tomllib

    with open(config, "rb") as fh:  # already read and checked by the parameter loader
        sections = tomllib.load(fh)
    unflown = [c for c in registry.names() if c in sections and c not in flown]
    if unflown:
        names = ", ".join(f"[{c}]" for c in unflown)
        print(
            f"sitl-iasmc: warning: --config {config} sets {names}, but this command flies"
            f" {', '.join(sorted(flown))} (--controller {unflown[0]} or all flies them)",
            file=sys.stderr,
        )


def lost_control_line(controller: str, runs: list[dict]) -> str:
    """A line for the terminal when some of a controller's flights lost control ('' when none did)."""
    flights = [r.get("flight") or {} for r in runs]
    lost = [
        (f.get("lost_control_at_s"), r["seed"], f.get("lost_control_by"))
        for f, r in zip(flights, runs)
        if f.get("lost_control")
    ]
    if not lost:
        return ""
    diverged = sum(bool(f.get("diverged")) for f in flights)
    at, seed, by = min(lost, key=lambda x: (math.inf if x[0] is None else x[0], x[1]))
    why = {"angle": ", its angle error beyond the bound", "saturation": ", its torque saturated"}.get(by, "")
    when = f"{'first ' if len(lost) > 1 else ''}at {'?' if at is None else f'{at:.2f}'} s (seed {seed}{why})"
    return (
        f"{controller.upper()}: lost control in {len(lost)} of {len(runs)} flights ({diverged} diverged), {when};"
        " metrics.json has flight.lost_control, lost_control_at_s and lost_control_by"
    )


class Flights:
    """The flights of one sim or run: their folder, their metrics and records, and what is written."""

    def __init__(self, args: argparse.Namespace, params: Params, kind: str):
        self.args, self.params = args, params
        self.jobs = plan(args, params)
        _warn_unflown_sections(getattr(args, "config", None), {c for c, _ in self.jobs})
        self.folder = OutputFolder(
            args.out or Path("out") / f"{kind}-{params.scenario.name}",
            overwrite=args.overwrite,
            same=lambda folder: same_run(folder, getattr(args, "argv", []), params),
        )
        self.out = self.folder.path
        self.runs: list[dict] = []
        self.records: dict = {}  # the first record of each controller, for the figures
        self.summary_written = False
        self.figures: list[Path] = []
        self.timing: dict | None = None  # the whole command's (metrics.json top level)

    def wants_record(self, controller: str) -> bool:
        """Whether the figures will need this controller's next record (its first, unless --no-figures)."""
        return not self.args.no_figures and controller not in self.records

    def add(self, run: dict, record=None) -> None:
        """A flight's RUN, and its record if the figures may need it (the first of each controller)."""
        self.runs.append(run)
        if record is not None:
            self.records.setdefault(record.controller, record)

    def finish(self) -> None:
        """metrics.json, params.json and (unless --no-figures) the figures."""
        from sitl_iasmc import metrics

        self.folder.claim("metrics.json", "params.json")
        write_json(self.out / "metrics.json", metrics.document(self.runs, self.timing))
        write_json(self.out / "params.json", run_info(self.params, getattr(self.args, "argv", [])))
        self.summary_written = True
        if not self.args.no_figures:
            before = _pngs(self.out)
            try:
                self.figures = figures(list(self.records.values()), self.out, self.params)
                if len({r["seed"] for r in self.runs}) > 1:
                    from groundstation.figures import distribution_figures

                    self.figures += distribution_figures(self.runs, self.out)
            finally:  # interrupted too: whatever PNG appeared or changed is ours
                self.folder.claim(*sorted(name for name, stamp in _pngs(self.out).items() if before.get(name) != stamp))

    def print_tables(self, console, no_claims_because: str = "") -> None:
        """The results table and, for the paper's full 12 s run with an IASMC, its claims."""
        from sitl_iasmc import claims
        from sitl_iasmc.tables import claims_table, results_table

        p = self.params
        flown = [r for r in self.runs if not (r.get("flight") or {}).get("diverged")]
        if flown:
            console.print(results_table(flown, p.scenario.name))
        for controller in dict.fromkeys(r["controller"] for r in self.runs):
            mine = [r for r in self.runs if r["controller"] == controller]
            if not any(r in flown for r in mine):
                console.print(
                    f"{controller.upper()}: every flight diverged ({len(mine)} of {len(mine)}; metrics.json has"
                    " flight.diverged and no metrics for them)"
                )
            elif line := lost_control_line(controller, mine):
                console.print(line)
        if len({r["seed"] for r in self.runs}) > 1:
            from sitl_iasmc.summary import summarise, summary_table

            n = len({r["seed"] for r in self.runs})
            console.print(summary_table(summarise(self.runs), f"{p.scenario.name}: {n} seeds per controller"))
        if p.scenario.name != "paper-attitude":
            return
        if p.scenario.duration_s < 12.0:
            console.print("claims: the paper's claims are checked on its full 12 s run only")
        elif no_claims_because:
            console.print(f"claims: not checked: {no_claims_because}")
        elif rows := claims.check(flown, p):
            console.print(claims_table(rows))

    def print_where(self, console) -> None:
        figs = f"   figures: {len(self.figures)} PNGs in {self.out}" if self.figures else ""
        console.print(f"metrics: {self.out / 'metrics.json'}" + figs)

    def interrupted(self, done: int, kept: str) -> str:
        """For Interrupted's message: how far the flights got (`done` flown) and what `--out` keeps
        (`kept`: the flights' own files, '' if none)."""
        total = len(self.jobs)
        if self.summary_written:
            figs = ", some figures" if not self.args.no_figures else ""
            return f"after all {total} flights; kept in {self.out}: metrics.json, params.json, {kept}{figs}"
        return f"after {done} of {total} flights; kept in {self.out}: {kept or 'nothing'}; no metrics.json"


def _pngs(folder: Path) -> dict[str, int]:
    return {p.name: p.stat().st_mtime_ns for p in folder.glob("*.png")}
