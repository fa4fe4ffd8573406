"""`sitl-iasmc run`: vehicle and controller as separate processes on loopback, flight by flight."""

from __future__ import annotations

import argparse
import sys

from sitl_iasmc import ctrlc
from sitl_iasmc.cli import common, flights
from sitl_iasmc.params import ParamError


def register(sub) -> None:
    p = sub.add_parser(
        "run",
        help="the main job: vehicle and controller as separate processes on loopback",
        description="Fly vehicle and controller as separate processes over UDP loopback (lockstep by default).",
    )
    common.add_param_args(p)
    flights.add_flight_args(p, "every controller in turn")
    p.add_argument("--realtime", action="store_true", help="real time instead of lockstep")
    p.add_argument(
        "--output", default="motors", choices=("motors", "torques", "attitude-target"), help="controller output format"
    )
    flights.add_out_args(p, "out/run-SCENARIO")
    common.add_signing_arg(p, "sign the link between the processes with this 32-byte key")
    p.add_argument(
        "--faults",
        metavar="SPEC",
        help="put a fault relay between vehicle and controller, e.g. "
        "loss=0.2,dup=0.01,reorder=0.01,delay_ms=10,jitter_ms=5,seed=1 (see sitl-iasmc faults --help)",
    )
    p.set_defaults(func=run, stop_on_sigterm=True)


def run(args: argparse.Namespace) -> int:
    from sitl_iasmc.cli.faults import fault_plan
    from sitl_iasmc.orchestra import RunError, flown_by, fly_two_processes, merged_metrics

    params = common.load(args)
    if args.faults is not None and not args.faults.strip():
        raise ParamError("--faults: an empty spec (e.g. --faults loss=0.2,seed=1)")
    plan = fault_plan(args.faults) if args.faults else None  # refuse a bad spec before any process starts
    common.signing_key(args.signing_key)  # and a bad key
    batch = flights.Flights(args, params, "run")
    mode = "realtime" if args.realtime else "lockstep"
    console = common.console()
    begun = 0
    try:
        with ctrlc.kept():  # a Ctrl-C noted as well as raised: one swallowed is not lost (ctrlc.py)
            for controller, seed in batch.jobs:
                name = f"{controller}_seed{seed}"
                argv = [*common.param_argv(args), "--seed", str(seed)]
                if args.signing_key:
                    argv += ["--signing-key", args.signing_key]
                console.print(
                    f"flying {controller} seed {seed} ({mode}, two processes"
                    + (f", fault relay: {plan.describe()}" if plan else "")
                    + ") ..."
                )
                batch.folder.claim(f"flights/{name}/")
                begun += 1
                try:
                    fly_two_processes(
                        argv,
                        controller,
                        batch.out / "flights" / name,
                        args.realtime,
                        timeout_s=60 + 20 * params.scenario.duration_s,
                        output=args.output,
                        faults=args.faults,
                    )
                except RunError as exc:
                    print(f"sitl-iasmc run: {exc}", file=sys.stderr)
                    return 1
                ctrlc.check()  # one swallowed as the flight ended
                batch.add(*merged_metrics(batch.out / "flights" / name, params, controller, seed, mode, args.output))
            batch.finish()
    except KeyboardInterrupt:
        kept = (
            f"the logs and records of the {begun} flight{'s' if begun != 1 else ''} begun in flights/" if begun else ""
        )
        raise common.Interrupted(f"child processes stopped; {batch.interrupted(len(batch.runs), kept)}") from None
    attitude_target = args.output == "attitude-target"
    flown = batch.runs
    # each column headed by what flew (metrics.json keeps the controller's name): under attitude-target
    # the controller's outer loop and the vehicle's own PID rate loop, not the controller's inner loop
    batch.runs = [{**r, "controller": flown_by(r["controller"], args.output)} for r in flown]
    try:
        batch.print_tables(
            console, "with --output attitude-target the vehicle's own rate loop flew" if attitude_target else ""
        )
    finally:
        batch.runs = flown
    _print_link(console, batch.runs[0].get("link", {}), args.realtime)
    batch.print_where(console)
    return 0


def _print_link(console, link: dict, realtime: bool) -> None:
    console.print(
        f"link: turnaround p50 {link.get('turnaround_us_p50', float('nan')):.0f} us, "
        f"p99 {link.get('turnaround_us_p99', float('nan')):.0f} us, retransmits {link.get('retransmits')}"
        + (f", deadline misses {link.get('deadline_misses')}" if realtime else "")
    )
    if "faults" in link:
        f = link["faults"]
        console.print(
            "fault relay: "
            + "; ".join(
                f"{d} {f[d]['received']} in, {f[d]['dropped']} lost, {f[d]['duplicated']} dup, "
                f"{f[d]['reordered']} reordered, {f[d]['corrupted']} corrupted"
                for d in ("fwd", "back")
            )
        )
