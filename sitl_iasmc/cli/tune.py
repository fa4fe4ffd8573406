"""`sitl-iasmc tune`: search a controller's gains for the least angle error within a torque-TV limit,
on the sweep's Dask engine; best.toml, tune.json, history.parquet and figures in --out."""

from __future__ import annotations

import argparse
import datetime
import hashlib
import json
import math
import sys
import time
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

TUNE_JSON = "tune.json"
FEW_GENERATIONS = 10  # below this, a warning: the budget buys the optimiser hardly a search
SCHEMA = "sitl-iasmc/tune/1"


def _gains_help() -> str:
    from sitl_iasmc.tune.space import GAINS

    return "; ".join(f"{c}: " + ", ".join(f"{g.name} {g.bounds_text()}" for g in gs) for c, gs in GAINS.items())


def register(sub) -> None:
    from sitl_iasmc.tune import optimisers
    from sitl_iasmc.tune import spec as S

    p = sub.add_parser(
        "tune",
        help="tune a controller's gains: least angle RMSE within a torque-TV limit (best.toml, tune.json)",
        description="Minimise the mean over the roll, pitch and yaw axes of the angle RMSE after 2 s (each a mean "
        "over the training seeds) subject to the mean torque total variation <= --max-tv per axis, over the "
        "controller's gains (roll and pitch share a value), flying each generation of candidates x seeds with "
        "the fleet engine on a Dask cluster. Then the best on the validation seeds. Gains and bounds: " + _gains_help(),
    )
    common.add_param_args(p)
    p.add_argument(
        "--controller",
        required=True,
        metavar="NAME",
        help="a controller's name (iasmc, smc, pid, esmc, or an installed one) or module.path:Name",
    )
    p.add_argument("--seeds", type=int, metavar="N", help=f"training seeds from --seed (default: {S.SEEDS})")
    p.add_argument("--validate-seed", type=int, metavar="S", help=f"first validation seed (default: {S.VALIDATE_SEED})")
    p.add_argument(
        "--validate-seeds",
        type=int,
        metavar="N",
        help=f"validation seeds, never seen by the search (default: {S.VALIDATE_SEEDS}; 0 skips)",
    )
    p.add_argument(
        "--max-tv",
        metavar="R,P,Y",
        help=f"mean torque total variation limit per axis, N m/s (default: {','.join(map(str, S.MAX_TV))})",
    )
    p.add_argument(
        "--budget", type=int, metavar="FLIGHTS", help=f"training flights for the search (default: {S.BUDGET:,})"
    )
    p.add_argument(
        "--gains",
        metavar="K1,K2,...",
        help="tune only these gains (names as listed above); NAME=LO:HI replaces a gain's bounds",
    )
    p.add_argument(
        "--optimiser",
        default="de",
        choices=optimisers.OPTIMISERS,
        help="de (scipy's differential evolution, default), cma (CMA-ES; pip install cma), optuna (TPE; pip "
        "install optuna)",
    )
    p.add_argument(
        "--uncertainty",
        metavar="SCENARIO|FILE",
        help="fly every candidate over this [uncertainty] set (a scenario's, e.g. paper-attitude-robust, or a TOML "
        "file's), drawn per seed, its extremes flown too; a scenario's own [uncertainty] applies without it",
    )
    p.add_argument("--population", type=int, metavar="N", help="candidates per generation (default: 4 + 3 ln D)")
    p.add_argument("--search-seed", type=int, default=1, metavar="N", help="the optimiser's seed (default: 1)")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, metavar="N", help=common.WORKERS_HELP)
    where.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="fly on a running Dask cluster instead")
    p.add_argument("--out", metavar="DIR", help="output folder (default: out/tune-CONTROLLER)")
    p.add_argument("--resume", action="store_true", help="continue the run in --out (the same spec; budget may grow)")
    add_overwrite_arg(p)
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    p.set_defaults(func=run, stop_on_sigterm=True)


def resolve(args: argparse.Namespace):
    from sitl_iasmc.params import uncertainty_items
    from sitl_iasmc.tune import spec as S

    drawn = uncertainty_items(args.uncertainty) if getattr(args, "uncertainty", None) else []
    return S.resolve(
        args.controller,
        args.scenario,
        args.config,
        [*drawn, *args.overrides],
        args.seed,
        args.seeds,
        args.validate_seed,
        args.validate_seeds,
        args.max_tv,
        args.budget,
        args.gains,
        args.optimiser,
        args.population,
        args.search_seed,
    )


def token(identity: dict[str, Any]) -> str:
    return hashlib.sha256(json.dumps(identity, sort_keys=True).encode()).hexdigest()[:12]


def _folder(args, spec) -> tuple[Path, dict[str, Any] | None, list[dict[str, Any]]]:
    """--out (a fresh run first removes the previous outputs); with --resume, its tune.json (the same
    spec, or one line naming the first difference) and history."""
    from sitl_iasmc.tune import history
    from sitl_iasmc.tune.spec import difference

    path = Path(args.out or Path("out") / f"tune-{spec.controller}")
    if not args.resume:
        if not args.overwrite:
            kept_run(path, TUNE_JSON, "tuning run", spec.identity(), ("done",))
        folder = OutputFolder(path, overwrite=args.overwrite)
        folder.claim(TUNE_JSON, history.HISTORY, history.BEST)
        return folder.path, None, []
    out, doc = resumed(path, TUNE_JSON, "tuning run", spec.identity(), difference)
    rows = history.read(out)
    done = max((int(r["generation"]) for r in rows), default=0)
    if done > spec.generations:
        raise ParamError(
            f"--resume: --budget {spec.budget} allows {spec.generations} generations; {out} already holds {done}"
        )
    return out, doc, rows


def _versions() -> dict[str, str]:
    from importlib import metadata

    out = {"python": sys.version.split()[0]}
    for name in ("sitl-iasmc", "numpy", "numba", "scipy", "cma", "optuna", "dask", "distributed", "pyarrow"):
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "-"
    return out


def run(args: argparse.Namespace) -> int:
    if args.workers is not None and args.workers < 1:
        raise ParamError(f"--workers must be >= 1 (got {args.workers})")
    common.check_scheduler(args.scheduler)
    spec = resolve(args)
    for line in spec.notes:
        print(f"sitl-iasmc: warning: {line}", file=sys.stderr)
    out, previous, rows = _folder(args, spec)
    figures = _EarlierFigures(out, previous or {})
    commit, dirty = git_commit()
    doc = previous or {"schema": SCHEMA, "tool": "sitl-iasmc", "runs": []}
    doc["spec"] = {**spec.describe(), "identity": spec.identity()}  # the budget may have grown
    this_run: dict[str, Any] = {
        "started": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "command": " ".join(["sitl-iasmc", *getattr(args, "argv", [])]),
        "versions": _versions(),
        "git_commit": commit,
        "git_dirty": dirty,
        "status": "interrupted",
    }
    doc["runs"].append(this_run)
    doc["status"] = "running"
    write_json(out / TUNE_JSON, doc)
    console = common.console()
    if rows:
        console.print(f"resume: {max(int(r['generation']) for r in rows)} generations already in {out}")
    each = f"{spec.n_seeds} seeds" + (f" + {len(spec.extremes)} extremes of the set" if spec.extremes else "")
    drawn = spec.start.uncertainty.draws if spec.start.uncertainty.active else ()
    over = f", each seed's vehicle drawn from {len(drawn)} keys ({', '.join(k for k, _ in drawn)})" if drawn else ""
    console.print(
        f"tune {spec.controller} on {spec.scenario}{' + ' + spec.config if spec.config else ''}{over}: "
        f"{len(spec.space.dims)} dimensions ({', '.join(spec.space.dims)}); "
        f"{spec.optimiser}, {spec.population} candidates x ({each}) per generation, "
        f"{spec.generations} generations ({spec.generations * spec.per_generation:,} of --budget {spec.budget:,} flights)"
    )
    if spec.generations < FEW_GENERATIONS:
        console.print(
            f"tune: warning: {spec.generations} generation{'s' if spec.generations != 1 else ''} only: an optimiser "
            f"needs more (--budget {FEW_GENERATIONS * spec.per_generation:,} gives {FEW_GENERATIONS})"
        )
    start = time.perf_counter()
    try:
        result, tuner = _tune(args, spec, out, rows, doc, this_run, console, figures)
    finally:
        this_run["wall_s"] = round(time.perf_counter() - start, 3)
        doc["wall_s"] = round(sum(r.get("wall_s", 0.0) for r in doc["runs"]), 3)
        doc["status"] = this_run["status"]
        write_json(out / TUNE_JSON, doc)
    _finish(args, spec, out, result, tuner, doc, console, figures)
    return 0


class _EarlierFigures:
    """The tuning figures an earlier run drew in --out, while they are there: only files of the tune's own
    names (history.FIGURES) that sitl-iasmc listed as its outputs (one of those names it did not write is
    never touched), and how many candidates of the history they show (tune.json's `figures`; None if not
    recorded). Once the history holds other candidates they show a run that is no more: they are removed,
    saying so; figures are derived outputs a run without --no-figures draws again, not results."""

    def __init__(self, out: Path, previous: dict[str, Any]):
        from sitl_iasmc.tune import history

        self.out = out
        listing = out / OUTPUT_LIST
        listed = set(listing.read_text().splitlines()) if listing.is_file() else set()
        self.files = [n for n in history.FIGURES if n in listed and (out / n).is_file()]
        drawn = previous.get("figures")
        self.shows = drawn.get("candidates") if isinstance(drawn, dict) else None

    def stale_for(self, candidates: int, finished: bool) -> bool:
        """Whether they no longer show a history of `candidates`: a count they do not show (not recorded:
        known only at the end, when no figures will be drawn over them)."""
        if not self.files:
            return False
        return candidates != self.shows if self.shows is not None else finished

    def remove(self, doc: dict[str, Any], console) -> None:
        for name in self.files:
            (self.out / name).unlink(missing_ok=True)
        doc.pop("figures", None)
        console.print(
            f"tune: removed the earlier figures {', '.join(self.files)} from {self.out}: they showed the history "
            "before this run (figures are derived, not results: a run without --no-figures draws them again)",
            highlight=False,
        )
        self.files = []


def _tune(args, spec, out, rows, doc, this_run, console, figures):
    from sitl_iasmc.cli.sweep import _warm, connected
    from sitl_iasmc.sweep import cluster
    from sitl_iasmc.tune import history
    from sitl_iasmc.tune.engine import TuneError, Tuner, dask_flyer

    _warm(console, (spec.controller,))
    tuner = None
    try:
        work_s = None if cluster.dask_asked_for(args.workers, args.scheduler) else _work_s(spec)
        with connected(args, console, work_s) as (client, workers):
            from sitl_iasmc.sweep.task import warm_up

            client.run(warm_up)  # each worker loads the compiled engine now: the rates then say what flying costs
            this_run.update(workers=workers, scheduler=args.scheduler)
            if isinstance(client, cluster.InProcess):
                this_run["in_process_threads"] = client.threads

            def saved(hist):
                history.write(out, hist, spec.space)
                if figures.stale_for(len(hist), finished=False):  # new candidates: an earlier run's figures
                    figures.remove(doc, console)
                doc["progress"] = {"generations_done": tuner.generation, "candidates": len(hist)}
                write_json(out / TUNE_JSON, doc)

            tuner = Tuner(
                spec,
                dask_flyer(client, token(spec.identity()), workers),
                rows,
                on_generation=saved,
                on_progress=lambda p: _progress_line(console, p),
            )
            result = tuner.run()
            if spec.validate_seeds:
                who = (
                    "the best, the start and the scenario's own gains" if result.defaults else "the best and the start"
                )
                console.print(f"validation: {who} on {spec.validate_seeds} seeds ...")
            tuner.validate(result)
        this_run["status"] = "done"
        this_run["flown"] = tuner.flown
        return result, tuner
    except cluster.SweepError as exc:
        this_run["status"] = f"failed: {exc}"
        raise common.LinkSetupError(str(exc)) from None
    except TuneError as exc:
        this_run["status"] = f"failed: {exc}"
        raise ParamError(str(exc)) from None
    except KeyboardInterrupt:
        g = tuner.generation if tuner else 0
        raise common.Interrupted(
            f"after {g} of {spec.generations} generations; kept in {out}: {history.HISTORY} "
            f"(every whole generation); `{common.resume_command(args, out)}` continues"
        ) from None


def _work_s(spec) -> float:
    """One core's seconds to fly the whole run: the references, every generation, the validation."""
    from sitl_iasmc.sweep import batch

    flights = 2 * spec.n_seeds + spec.generations * spec.per_generation + 3 * spec.validate_seeds
    return batch.work_s([(spec.start, spec.controller, s) for s in spec.seeds], flights)


def _f3(v) -> str:
    return " ".join("-" if (isinstance(x, float) and math.isnan(x)) else f"{x:.3f}" for x in v)


def _progress_line(console, p) -> None:
    if p.generation == 0:
        b = p.best
        console.print(
            f"references: start objective {b.score.objective:.4f} deg" if b else "references flown", highlight=False
        )
        return
    b = p.best
    rate = p.flown_now / max(1e-9, p.elapsed_s)
    best = (
        f"best {b.score.objective:.4f} deg ({'feasible' if b.score.feasible else 'infeasible'}; "
        f"RMSE {_f3(b.score.rmse)}, TV {_f3(b.score.tv)})"
        if b
        else "best -"
    )
    console.print(
        f"gen {p.generation:3d}/{p.generations}  flights {p.flights_done:,}/{p.flights_total:,}  {best}  "
        f"{rate:,.0f} flights/s  candidates lost control {p.lost_control_candidates}, diverged {p.diverged_candidates}",
        highlight=False,
    )


def _score_doc(s) -> dict[str, Any]:
    return {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in s.to_dict().items()}


def _gains_doc(spec, cand) -> dict[str, Any]:
    out = {}
    for section, key in spec.space.tuned_keys():
        v = getattr(getattr(cand.params, section), key)
        out[f"{section}.{key}"] = list(v) if isinstance(v, tuple) else v
    return out


def _finish(args, spec, out, result, tuner, doc, console, figures) -> None:
    from sitl_iasmc.tune import history

    history.write(out, result.history, spec.space)
    command = " ".join(["sitl-iasmc", *getattr(args, "argv", [])])
    (out / history.BEST).write_text(history.best_toml(spec, result.best, command))
    search = [c for c in result.history if c.role == "search"]
    n_ref = sum(c.score.flights for c in result.history if c.role != "search")
    named = {"best": result.best, "start": result.start, **({"defaults": result.defaults} if result.defaults else {})}
    doc["result"] = {
        name: {
            "generation": c.generation,
            "index": c.index,
            "role": c.role,
            "gains": _gains_doc(spec, c),
            "search_values": c.values,
            "training": _score_doc(c.score),
            "validation": _score_doc(result.validation[name]) if name in result.validation else None,
        }
        for name, c in named.items()
    }
    doc["budget"] = {
        "budget_flights": spec.budget,
        "search_flights": sum(c.score.flights for c in search),
        "generations": max((c.generation for c in search), default=0),
        "candidates": len(search),
        "reference_flights": n_ref,
        "validation_flights": sum(s.flights for s in result.validation.values()),
        "diverged_candidates": sum(c.score.diverged > 0 for c in result.history),
        "lost_control_candidates": sum(c.score.lost_control > 0 for c in result.history),
        "infeasible_candidates": sum(not c.score.feasible for c in result.history),
        "flown_by_this_run": tuner.flown,
    }
    doc["optimiser"] = result.record
    doc["status"] = "done"
    if not args.no_figures:
        doc.pop("figures", None)  # until these are drawn: what a failed drawing leaves shows nothing known
    write_json(out / TUNE_JSON, doc)  # the results, before any figure (a full disk there loses none of them)
    if not args.no_figures:
        from groundstation import tune_figures

        with open(out / OUTPUT_LIST, "a") as fh:  # listed before they are written, as every output is
            fh.writelines(f"{name}\n" for name in history.FIGURES)
        paths = tune_figures.figures(spec, result, out)
        doc["figures"] = {"files": [p.name for p in paths], "candidates": len(result.history)}
    elif figures.stale_for(len(result.history), finished=True):
        figures.remove(doc, console)
    write_json(out / TUNE_JSON, doc)
    _table(console, spec, named, result)
    for line in _verdict_lines(result):
        console.print(f"tune: warning: {line}")
    console.print(f"best: {out / history.BEST}   history: {out / history.HISTORY} ({len(result.history)} candidates)")


def _verdict_lines(result) -> list[str]:
    """What a user must not miss about the best: no candidate feasible, or the best no better than its
    start on the seeds the search never saw, or losing control or over the limit there."""
    out = []
    best, v = result.best, result.validation
    if not best.score.feasible:
        why = "lost control on some flight" if best.score.lost_control else "over the TV limit"
        out.append(f"no candidate was feasible: the best is the least infeasible ({why}); best.toml says INFEASIBLE")
    if "best" in v and "start" in v and v["best"].score >= v["start"].score and best is not result.start:
        out.append(
            f"on the validation seeds the best ({v['best'].objective:.4g} deg) does no better than the start "
            f"({v['start'].objective:.4g} deg)"
        )
    if "best" in v and v["best"].lost_control:
        out.append(f"the best lost control on {v['best'].lost_control} of {v['best'].flights} validation flights")
    elif "best" in v and not v["best"].feasible:
        out.append("the best is over the TV limit on the validation seeds' mean")
    return out


def _table(console, spec, named, result) -> None:
    from rich.table import Table

    t = Table(
        caption="deg, N m/s, N m; (+-): the 95 % interval of the mean; ok: within the TV limit; lost: flights that "
        "lost control; div: diverged"
    )
    v = spec.validation_seeds
    beside = f"beside validation seeds {v.start}-{v.stop - 1}" if len(v) else "(no validation seeds)"
    t.title = (
        f"{spec.controller}: training seeds {spec.seeds.start}-{spec.seeds.stop - 1} {beside}; TV limit "
        f"{', '.join(f'{x:g}' for x in spec.max_tv)} N m/s"
    )
    columns = ("candidate", "seeds", "objective", "RMSE r p y", "max r p y", "TV r p y", "effort", "ok", "lost", "div")
    for col in columns:
        t.add_column(col)
    for name, c in named.items():
        for which, s in (("training", c.score), ("validation", result.validation.get(name))):
            if s is None:
                continue
            t.add_row(
                name,
                which,
                f"{s.objective:.4f}",
                _f3(s.rmse) + ("" if which == "training" or math.isnan(s.rmse_ci95[0]) else f" (+-{_f3(s.rmse_ci95)})"),
                _f3(s.max_err),
                _f3(s.tv),
                f"{s.effort:.4f}",
                "yes" if s.feasible else "no",
                str(s.lost_control),
                str(s.diverged),
            )
    console.print(t)
