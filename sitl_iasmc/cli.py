"""`sitl-iasmc`: the command line (DESIGN.md section 9)."""

from __future__ import annotations

import argparse
import dataclasses
import json
import signal
import statistics
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from sitl_iasmc import __version__
from sitl_iasmc.params import ParamError, Params, load_params, scenario_names

EXIT_USAGE = 2


class LinkSetupError(RuntimeError):
    """A URL or port that cannot be used (raised with a message naming it)."""


class OutputDirError(RuntimeError):
    """An output folder that cannot be made or written."""


def out_dir(path: str | Path, flag: str = "--out") -> Path:
    """The output folder, made if needed; a clear error (not a traceback) if that cannot be."""
    p = Path(path)
    try:
        p.mkdir(parents=True, exist_ok=True)
        probe = p / ".write-test"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        raise OutputDirError(f"{flag} {p}: cannot write there ({exc.strerror})") from None
    return p


def out_file(path: str | Path, flag: str) -> Path:
    """An output file whose folder is made if needed, checked before any work starts."""
    p = Path(path)
    if p.is_dir():
        raise OutputDirError(f"{flag} {p}: is a folder; give a file name")
    out_dir(p.parent, flag)
    return p


def _add_param_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scenario", default="paper-attitude", help=f"shipped scenario ({', '.join(scenario_names())})")
    p.add_argument("--config", metavar="FILE", help="TOML file layered over the scenario")
    p.add_argument(
        "--set",
        metavar="K=V",
        action="append",
        default=[],
        dest="overrides",
        help="override one parameter, e.g. --set actuator.delay_s=0.01 (repeatable)",
    )
    p.add_argument("--seed", type=int, help="noise seed (default: the scenario's)")


def _add_health_arg(p: argparse.ArgumentParser) -> None:
    from sitl_iasmc.link.health import default_url

    p.add_argument(
        "--health",
        default=default_url(),
        metavar="URL|none",
        help="answer heartbeat probes here (sitl-iasmc probe), e.g. udpin:127.0.0.1:14600 "
        "(default: $SITL_IASMC_HEALTH, else none)",
    )


def _params(args: argparse.Namespace) -> Params:
    return load_params(args.scenario, args.config, args.overrides, args.seed)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="sitl-iasmc",
        description="MAVLink software-in-the-loop bridge for the Improved Adaptive Sliding Mode Controller.",
    )
    parser.add_argument("--version", action="version", version=f"sitl-iasmc {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    from sitl_iasmc.link.health import DEFAULT_PROBE_URL, probe_default

    sim = sub.add_parser(
        "sim",
        help="fly a scenario in one process (no sockets); metrics, figures, table",
        description="Fly a scenario in-process and write metrics.json, figures and a table.",
    )
    _add_param_args(sim)
    sim.add_argument(
        "--controller",
        default="iasmc",
        choices=("iasmc", "smc", "pid", "all"),
        help="inner rate loop; `all` flies the three on identical noise (default: iasmc)",
    )
    sim.add_argument(
        "--seeds", type=int, default=1, metavar="N", help="fly N consecutive seeds from --seed (default: 1)"
    )
    sim.add_argument("--out", metavar="DIR", help="output folder (default: out/sim-SCENARIO)")
    sim.add_argument("--no-figures", action="store_true", help="skip the PNG figures")

    veh = sub.add_parser(
        "vehicle",
        help="the simulated quadrotor behind a PX4-like MAVLink face",
        description="The vehicle process: plant + sensors + PX4-like autopilot rules over MAVLink 2.",
    )
    _add_param_args(veh)
    veh.add_argument(
        "--offboard",
        default="udpout:127.0.0.1:14540",
        metavar="URL",
        help="where the companion controller listens (default: udpout:127.0.0.1:14540, as PX4 SITL)",
    )
    veh.add_argument(
        "--gcs",
        default="udpout:127.0.0.1:14550",
        metavar="URL|none",
        help="ground station (default: udpout:127.0.0.1:14550)",
    )
    mode = veh.add_mutually_exclusive_group()
    mode.add_argument(
        "--lockstep", dest="lockstep", action="store_true", default=True, help="advance only on each answer (default)"
    )
    mode.add_argument(
        "--realtime", dest="lockstep", action="store_false", help="physics on the wall clock, latest command held"
    )
    veh.add_argument(
        "--output",
        default="motors",
        choices=("motors", "torques"),
        help="how SET_ACTUATOR_CONTROL_TARGET controls are read (default: motors); "
        "SET_ATTITUDE_TARGET (the controller's attitude-target) is always accepted",
    )
    veh.add_argument(
        "--duration", type=float, metavar="S", help="seconds to fly (default: the scenario's; 0: until stopped)"
    )
    veh.add_argument("--out", metavar="DIR", help="write vehicle_record.npz and a truth-only metrics.json here")
    veh.add_argument("--signing-key", metavar="FILE", help="32-byte key file (mode 600): sign and require signatures")
    _add_health_arg(veh)
    veh.add_argument("-v", "--verbose", action="store_true", help="debug logging")

    ctl = sub.add_parser(
        "controller",
        help="the companion controller: EKF + PD + IASMC over MAVLink",
        description="The companion-computer process. Point --connect at our vehicle or at PX4 SITL.",
    )
    _add_param_args(ctl)
    ctl.add_argument(
        "--connect", default="udpin:0.0.0.0:14540", metavar="URL", help="pymavlink URL (default: udpin:0.0.0.0:14540)"
    )
    ctl.add_argument(
        "--gcs",
        default="udpout:127.0.0.1:14550",
        metavar="URL|none",
        help="ground station (default: udpout:127.0.0.1:14550)",
    )
    ctl.add_argument(
        "--controller", default="iasmc", choices=("iasmc", "smc", "pid"), help="inner rate loop (default: iasmc)"
    )
    ctl.add_argument(
        "--output",
        default="motors",
        choices=("motors", "torques", "attitude-target"),
        help="motors | torques: SET_ACTUATOR_CONTROL_TARGET (this vehicle; torques for PX4 <= 1.13); "
        "attitude-target: SET_ATTITUDE_TARGET body rates + thrust, for PX4 >= 1.14 and ArduPilot",
    )
    ctl.add_argument("--out", metavar="DIR", help="write controller_record.npz here")
    ctl.add_argument("--signing-key", metavar="FILE", help="32-byte key file (mode 600): sign and require signatures")
    _add_health_arg(ctl)
    ctl.add_argument("-v", "--verbose", action="store_true", help="debug logging")

    gcs = sub.add_parser(
        "gcs",
        help="the ground station: records a .tlog, shows a live dashboard",
        description="Ground station: listens, heartbeats as a GCS, records a .tlog, shows the flight.",
    )
    gcs.add_argument(
        "--listen",
        default="udpin:0.0.0.0:14550",
        metavar="URL",
        help="pymavlink URL (default: udpin:0.0.0.0:14550, QGC's port)",
    )
    gcs.add_argument("--tlog", metavar="FILE", help="record everything received to this .tlog")
    gcs.add_argument("--headless", action="store_true", help="log lines instead of the dashboard (CI, Docker)")
    gcs.add_argument(
        "--duration", type=float, default=0.0, metavar="S", help="stop after S seconds (default: until Ctrl-C)"
    )
    gcs.add_argument("--signing-key", metavar="FILE", help="32-byte key file (mode 600): sign and require signatures")
    gcs.add_argument(
        "--report",
        metavar="DIR",
        help="at the end, write the report of the recorded flight here "
        "(metrics.json, figures; the tlog goes to DIR/flight.tlog unless --tlog is given)",
    )
    _add_health_arg(gcs)
    gcs.add_argument("-v", "--verbose", action="store_true", help="debug logging")

    par = sub.add_parser(
        "param",
        help="list, get or set parameters of the controller and the vehicle",
        description="MAVLink parameter client. Controller gains live on component 191, autopilot settings on 1.",
    )
    par.add_argument(
        "--connect", default="udpin:0.0.0.0:14550", metavar="URL", help="pymavlink URL (default: udpin:0.0.0.0:14550)"
    )
    par.add_argument("--target", metavar="SYS:COMP", help="talk to this component only (e.g. 1:191)")
    par.add_argument("--signing-key", metavar="FILE")
    par.add_argument("action", choices=("list", "get", "set"))
    par.add_argument("name", nargs="?")
    par.add_argument("value", nargs="?", type=float)

    rep = sub.add_parser(
        "report",
        help="metrics and figures from a .tlog alone (ours or MAVProxy's)",
        description="Rebuild the flight record, metrics.json and the figures from a .tlog.",
    )
    rep.add_argument("tlog", metavar="TLOG")
    rep.add_argument("--out", required=True, metavar="DIR")
    rep.add_argument("--no-figures", action="store_true")

    run = sub.add_parser(
        "run",
        help="the main job: vehicle and controller as separate processes on loopback",
        description="Fly vehicle and controller as separate processes over UDP loopback (lockstep by default).",
    )
    _add_param_args(run)
    run.add_argument(
        "--controller",
        default="iasmc",
        choices=("iasmc", "smc", "pid", "all"),
        help="inner rate loop; `all` flies the three in turn on identical noise (default: iasmc)",
    )
    run.add_argument(
        "--seeds", type=int, default=1, metavar="N", help="fly N consecutive seeds from --seed (default: 1)"
    )
    run.add_argument("--realtime", action="store_true", help="real time instead of lockstep")
    run.add_argument(
        "--output", default="motors", choices=("motors", "torques", "attitude-target"), help="controller output format"
    )
    run.add_argument("--out", metavar="DIR", help="output folder (default: out/run-SCENARIO)")
    run.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    run.add_argument("--signing-key", metavar="FILE", help="sign the link between the processes with this 32-byte key")
    run.add_argument(
        "--faults",
        metavar="SPEC",
        help="put a fault relay between vehicle and controller, e.g. "
        "loss=0.2,dup=0.01,reorder=0.01,delay_ms=10,jitter_ms=5,seed=1 (see sitl-iasmc faults --help)",
    )

    flt = sub.add_parser(
        "faults",
        help="a UDP relay with seeded loss, delay, jitter, duplication, reordering, corruption",
        description="A real UDP relay between two MAVLink endpoints (e.g. vehicle -> relay -> controller) "
        "that damages datagrams on purpose, each direction on its own seeded random stream. "
        "The flags apply both ways; --spec can set one direction with fwd.KEY (listen -> "
        "forward side) or back.KEY.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    flt.add_argument(
        "--listen",
        required=True,
        metavar="URL",
        help="udpin:HOST:PORT the first side sends to (e.g. the vehicle's --offboard)",
    )
    flt.add_argument(
        "--forward",
        required=True,
        metavar="URL",
        help="udpout:HOST:PORT of the other side (e.g. the controller's --connect)",
    )
    flt.add_argument("--loss", type=float, default=0.0, metavar="P", help="probability a datagram is lost")
    flt.add_argument("--delay-ms", type=float, default=0.0, metavar="D", help="one-way delay")
    flt.add_argument("--jitter-ms", type=float, default=0.0, metavar="J", help="plus uniform -J..+J ms (may reorder)")
    flt.add_argument("--dup", type=float, default=0.0, metavar="P", help="probability a datagram is sent twice")
    flt.add_argument(
        "--reorder", type=float, default=0.0, metavar="P", help="probability a datagram is sent after the next one"
    )
    flt.add_argument(
        "--corrupt", type=float, default=0.0, metavar="P", help="probability one byte of a datagram is changed"
    )
    flt.add_argument("--seed", type=int, default=0, metavar="N", help="random seed")
    flt.add_argument(
        "--spec", metavar="SPEC", default="", help="KEY=VALUE,... over the flags, e.g. fwd.loss=0.3,back.delay_ms=5"
    )
    flt.add_argument("--stats", metavar="FILE", help="write what the relay did (JSON) here when it stops")
    flt.add_argument("--duration", type=float, default=0.0, metavar="S", help="stop after S seconds (0: until stopped)")

    prb = sub.add_parser(
        "probe",
        help="health check: ask a process's --health port for its heartbeat",
        description="Send a HEARTBEAT to a process's health port and wait for its own. Exit 0: it "
        "answered and is not in a CRITICAL/EMERGENCY state (the vehicle's failsafe); 1: not.",
    )
    prb.add_argument(
        "--connect",
        default=probe_default(),
        metavar="URL",
        help=f"udpout: to the health port (default: from $SITL_IASMC_HEALTH, else {DEFAULT_PROBE_URL})",
    )
    prb.add_argument("--timeout", type=float, default=3.0, metavar="S", help="seconds to wait (default: 3)")

    bench = sub.add_parser(
        "bench",
        help="print benchmark numbers (not a test)",
        description="Benchmarks: wall time, steps/s and real-time factor.",
    )
    bench.add_argument(
        "what",
        choices=("sim", "link", "all"),
        help="sim: the in-process paper-attitude run with the EKF; link: the two-process bridge",
    )
    bench.add_argument(
        "--repeat",
        type=int,
        default=5,
        metavar="N",
        help="timed runs of bench sim; the median is reported (default: 5)",
    )
    bench.add_argument("--json", action="store_true", help="print one JSON object")
    return parser


def _terminate(signum, frame):  # noqa: ARG001
    raise KeyboardInterrupt  # SIGTERM (timeout, CI cancel, docker stop) ends like Ctrl-C: children stopped


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.command in ("run", "sim", "bench", "report"):
        signal.signal(signal.SIGTERM, _terminate)
    try:
        if args.command == "sim":
            return cmd_sim(args)
        if args.command == "bench":
            return cmd_bench(args)
        if args.command == "vehicle":
            return cmd_vehicle(args)
        if args.command == "controller":
            return cmd_controller(args)
        if args.command == "run":
            return cmd_run(args)
        if args.command == "gcs":
            return cmd_gcs(args)
        if args.command == "report":
            return cmd_report(args)
        if args.command == "param":
            return cmd_param(args)
        if args.command == "probe":
            return cmd_probe(args)
        if args.command == "faults":
            return cmd_faults(args)
    except (ParamError, LinkSetupError) as exc:
        print(f"sitl-iasmc: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except OutputDirError as exc:
        print(f"sitl-iasmc: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("sitl-iasmc: interrupted; child processes stopped", file=sys.stderr)
        return 130
    return EXIT_USAGE  # pragma: no cover - argparse rejects unknown commands


# --- sim --------------------------------------------------------------------------------------------


def cmd_sim(args: argparse.Namespace) -> int:
    from rich.progress import Progress

    from sitl_iasmc import claims, metrics
    from sitl_iasmc.control.pipeline import CONTROLLERS
    from sitl_iasmc.sim import simulate
    from sitl_iasmc.tables import claims_table, results_table

    if args.seeds < 1:
        raise ParamError(f"--seeds must be >= 1 (got {args.seeds})")
    params = _params(args)
    controllers = list(CONTROLLERS) if args.controller == "all" else [args.controller]
    first_seed = params.scenario.seed
    seeds = list(range(first_seed, first_seed + args.seeds))
    out = out_dir(args.out or Path("out") / f"sim-{params.scenario.name}")
    (out / "records").mkdir(parents=True, exist_ok=True)
    console = _console()

    runs, firsts = [], {}
    jobs = [(c, s) for s in seeds for c in controllers]
    with Progress(console=console, transient=True, disable=len(jobs) == 1) as progress:
        task = progress.add_task("flying", total=len(jobs))
        for controller, seed in jobs:
            progress.update(task, description=f"{controller} seed {seed}")
            record, wall_s = simulate(params, controller, seed)
            record.save(out / "records" / f"{controller}_seed{seed}.npz")
            runs.append(metrics.run_metrics(record, wall_s))
            firsts.setdefault(controller, record)
            progress.advance(task)

    doc = metrics.document(runs)
    (out / "metrics.json").write_text(json.dumps(doc, indent=2) + "\n")
    (out / "params.json").write_text(json.dumps(params.to_dict(), indent=2) + "\n")
    figures = [] if args.no_figures else _figures(list(firsts.values()), out)

    console.print(results_table(runs, params.scenario.name))
    if params.scenario.name == "paper-attitude" and params.scenario.duration_s >= 12.0:
        rows = claims.check(runs, params)
        if rows:
            console.print(claims_table(rows))
    elif params.scenario.name == "paper-attitude":
        console.print("claims: the paper's claims are checked on its full 12 s run only")
    console.print(f"metrics: {out / 'metrics.json'}" + (f"   figures: {len(figures)} PNGs in {out}" if figures else ""))
    return 0


def _console():
    """rich output; 120 columns when not on a terminal (a log file, CI), not rich's 80."""
    from rich.console import Console

    return Console() if sys.stdout.isatty() else Console(width=120, soft_wrap=True)


def _figures(records: list, out: Path) -> list[Path]:
    from groundstation import figures

    paths = []
    for rec in records:
        paths += figures.flight_figures(rec, out, rec.controller if len(records) > 1 else "")
    ekf_rec = next((r for r in records if r.controller == "iasmc"), records[0])
    paths += figures.ekf_figures(ekf_rec, out)
    if len(records) > 1:
        paths += figures.comparison_figures(records, out)
    return paths


# --- processes -------------------------------------------------------------------------------------


def _logging(verbose: bool) -> None:
    import logging

    logging.basicConfig(
        level=logging.DEBUG if verbose else logging.INFO, format="%(asctime)s %(name)s: %(message)s", datefmt="%H:%M:%S"
    )
    logging.getLogger("pymavlink").setLevel(logging.WARNING)  # its per-stream signing chatter


def _key(path: str | None) -> bytes | None:
    from sitl_iasmc.link.signing import SigningKeyError, load_key

    if path is None:
        return None
    try:
        return load_key(path)
    except SigningKeyError as exc:
        raise LinkSetupError(str(exc)) from None


def _url(value: str | None) -> str | None:
    return None if value in (None, "none", "") else value


def cmd_vehicle(args: argparse.Namespace) -> int:
    from sitl_iasmc.link.endpoint import EndpointError
    from vehicle.runner import VehicleOptions, VehicleProcess

    _logging(args.verbose)
    params = _params(args)
    if args.duration is not None and args.duration < 0:
        raise ParamError(f"--duration must be >= 0 (got {args.duration})")
    opts = VehicleOptions(
        args.offboard,
        _url(args.gcs),
        args.lockstep,
        args.output,
        out_dir(args.out) if args.out else None,
        args.duration,
        signing_key=_key(args.signing_key),
        health_url=_url(args.health),
    )
    try:
        return VehicleProcess(params, opts).run()
    except EndpointError as exc:
        raise LinkSetupError(str(exc)) from None


def cmd_controller(args: argparse.Namespace) -> int:
    from sitl_iasmc.controller import ControllerOptions, ControllerProcess
    from sitl_iasmc.link.endpoint import EndpointError

    _logging(args.verbose)
    params = _params(args)
    opts = ControllerOptions(
        args.connect,
        _url(args.gcs),
        args.controller,
        args.output,
        out_dir(args.out) if args.out else None,
        signing_key=_key(args.signing_key),
        health_url=_url(args.health),
    )
    try:
        return ControllerProcess(params, opts).run()
    except EndpointError as exc:
        raise LinkSetupError(str(exc)) from None


def cmd_gcs(args: argparse.Namespace) -> int:
    from groundstation.station import GroundStation, StationOptions
    from sitl_iasmc.link.endpoint import EndpointError

    _logging(args.verbose)
    if args.duration < 0:
        raise ParamError(f"--duration must be >= 0 (got {args.duration})")
    report_dir = out_dir(args.report, "--report") if args.report else None
    tlog = out_file(args.tlog, "--tlog") if args.tlog else (report_dir / "flight.tlog" if report_dir else None)
    opts = StationOptions(args.listen, tlog, args.headless, args.duration, _key(args.signing_key), _url(args.health))
    try:
        status = GroundStation(opts).run()
    except EndpointError as exc:
        raise LinkSetupError(str(exc)) from None
    if report_dir is None:
        return status
    from groundstation.report import ReportError, report

    try:
        doc = report(tlog, report_dir, True)
    except ReportError as exc:
        print(f"sitl-iasmc gcs: no report: {exc}", file=sys.stderr)
        return 1
    print(f"report: {report_dir / 'metrics.json'} ({len(doc['runs'])} run)")
    return status


def fault_plan(spec: str, flags: dict | None = None):
    """The FaultPlan from flags (both directions) with a spec string over them; ParamError if bad."""
    from sitl_iasmc.link.faults import FaultSpecError, parse_plan

    base = ",".join(f"{k}={v}" for k, v in (flags or {}).items())
    try:
        return parse_plan(spec, parse_plan(base))
    except FaultSpecError as exc:
        raise ParamError(str(exc)) from None


def cmd_faults(args: argparse.Namespace) -> int:
    from sitl_iasmc.link.relay import Relay, RelayError

    _logging(False)
    flags = {
        "loss": args.loss,
        "delay_ms": args.delay_ms,
        "jitter_ms": args.jitter_ms,
        "dup": args.dup,
        "reorder": args.reorder,
        "corrupt": args.corrupt,
        "seed": args.seed,
    }
    plan = fault_plan(args.spec, flags)
    if args.duration < 0:
        raise ParamError(f"--duration must be >= 0 (got {args.duration})")
    try:
        relay = Relay(args.listen, args.forward, plan, out_file(args.stats, "--stats") if args.stats else None)
    except RelayError as exc:
        raise LinkSetupError(str(exc)) from None
    return relay.run(args.duration)


def cmd_probe(args: argparse.Namespace) -> int:
    from sitl_iasmc.link.endpoint import EndpointError
    from sitl_iasmc.link.health import probe

    if not args.timeout > 0:
        raise ParamError(f"--timeout must be > 0 (got {args.timeout})")
    if args.connect.startswith("udpin:"):
        raise LinkSetupError(
            f"--connect {args.connect}: the probe sends, so it takes udpout:HOST:PORT "
            "(the process listens on the udpin: URL given to its --health)"
        )
    try:
        healthy, line = probe(args.connect, args.timeout)
    except EndpointError as exc:
        raise LinkSetupError(str(exc)) from None
    print(line, file=sys.stdout if healthy else sys.stderr)
    return 0 if healthy else 1


def cmd_param(args: argparse.Namespace) -> int:
    from sitl_iasmc.link.endpoint import EndpointError
    from sitl_iasmc.param_client import ParamClient, ParamClientError

    target = None
    if args.target:
        try:
            sysid, compid = (int(x) for x in args.target.split(":"))
            target = (sysid, compid)
        except ValueError:
            raise ParamError(f"--target {args.target!r}: expected SYS:COMP, e.g. 1:191") from None
    if args.action in ("get", "set") and not args.name:
        raise ParamError(f"param {args.action}: name the parameter")
    if args.action == "set" and args.value is None:
        raise ParamError("param set: give NAME VALUE")
    try:
        client = ParamClient(args.connect, target, _key(args.signing_key))
        if args.action == "list":
            for (sysid, compid), values in client.list().items():
                for name, value in values.items():
                    print(f"{sysid}:{compid}  {name:<16} {value:g}")
        elif args.action == "get":
            (sysid, compid), value = client.get(args.name)
            print(f"{sysid}:{compid}  {args.name:<16} {value:g}")
        else:
            (sysid, compid), value, reason = client.set(args.name, args.value)
            print(f"{sysid}:{compid}  {args.name:<16} {value:g}")
            if reason:
                print(f"sitl-iasmc param: {reason}", file=sys.stderr)
                return 1
    except (ParamClientError, EndpointError) as exc:
        print(f"sitl-iasmc param: error: {exc}", file=sys.stderr)
        return 1
    return 0


def cmd_report(args: argparse.Namespace) -> int:

    from groundstation.report import ReportError, report
    from sitl_iasmc.tables import results_table

    try:
        doc = report(args.tlog, out_dir(args.out), not args.no_figures)
    except ReportError as exc:
        print(f"sitl-iasmc report: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    run = doc["runs"][0]
    _console().print(results_table(doc["runs"], run["scenario"]))
    print(f"metrics: {Path(args.out) / 'metrics.json'} ({len(list(Path(args.out).glob('*.png')))} figures)")
    return 0


def cmd_run(args: argparse.Namespace) -> int:

    from sitl_iasmc import claims, metrics
    from sitl_iasmc.control.pipeline import CONTROLLERS
    from sitl_iasmc.orchestra import RunError, fly_two_processes, merged_metrics
    from sitl_iasmc.tables import claims_table, results_table

    params = _params(args)
    controllers = list(CONTROLLERS) if args.controller == "all" else [args.controller]
    seeds = list(range(params.scenario.seed, params.scenario.seed + max(1, args.seeds)))
    out = out_dir(args.out or Path("out") / f"run-{params.scenario.name}")
    mode = "realtime" if args.realtime else "lockstep"
    if args.faults is not None and not args.faults.strip():
        raise ParamError("--faults: an empty spec (e.g. --faults loss=0.2,seed=1)")
    plan = fault_plan(args.faults) if args.faults else None  # refuse a bad spec before any process starts
    console = _console()
    runs, records = [], {}
    for seed in seeds:
        for controller in controllers:
            flight_dir = out / "flights" / f"{controller}_seed{seed}"
            common = [a for a in _param_argv(args)] + ["--seed", str(seed)]
            if args.signing_key:
                _key(args.signing_key)  # refuse a bad key here, before any process starts
                common += ["--signing-key", args.signing_key]
            console.print(
                f"flying {controller} seed {seed} ({mode}, two processes"
                + (f", fault relay: {plan.describe()}" if plan else "")
                + ") ..."
            )
            try:
                fly_two_processes(
                    common,
                    controller,
                    flight_dir,
                    args.realtime,
                    timeout_s=60 + 20 * params.scenario.duration_s,
                    output=args.output,
                    faults=args.faults,
                )
            except RunError as exc:
                print(f"sitl-iasmc run: {exc}", file=sys.stderr)
                return 1
            run, rec = merged_metrics(flight_dir, params, controller, seed, mode, args.output)
            runs.append(run)
            records.setdefault(controller, rec)
    doc = metrics.document(runs)
    (out / "metrics.json").write_text(json.dumps(doc, indent=2) + "\n")
    figures = [] if args.no_figures else _figures(list(records.values()), out)
    console.print(results_table(runs, params.scenario.name))
    if (
        params.scenario.name == "paper-attitude"
        and params.scenario.duration_s >= 12.0
        and args.output != "attitude-target"
    ):
        console.print(claims_table(claims.check(runs, params)))
    link = runs[0].get("link", {})
    console.print(
        f"link: turnaround p50 {link.get('turnaround_us_p50', float('nan')):.0f} us, "
        f"p99 {link.get('turnaround_us_p99', float('nan')):.0f} us, retransmits {link.get('retransmits')}"
        + (f", deadline misses {link.get('deadline_misses')}" if args.realtime else "")
    )
    if "faults" in link:
        f = link["faults"]
        console.print(
            "fault relay: "
            + "; ".join(
                f"{d} {f[d]['received']} in, {f[d]['dropped']} lost, {f[d]['duplicated']} dup, {f[d]['reordered']} reordered, "
                f"{f[d]['corrupted']} corrupted"
                for d in ("fwd", "back")
            )
        )
    console.print(f"metrics: {out / 'metrics.json'}" + (f"   figures: {len(figures)} PNGs in {out}" if figures else ""))
    return 0


def _param_argv(args: argparse.Namespace) -> list[str]:
    argv = ["--scenario", args.scenario]
    if args.config:
        argv += ["--config", args.config]
    for item in args.overrides:
        argv += ["--set", item]
    return argv


# --- bench ------------------------------------------------------------------------------------------


def bench_sim(repeat: int) -> dict[str, Any]:
    """Median of `repeat` timed in-process paper-attitude runs (IASMC, EKF in the loop), after a warm-up."""
    from sitl_iasmc.sim import simulate

    params = load_params("paper-attitude")
    simulate(params.replace(scenario=dataclasses.replace(params.scenario, duration_s=1.0)))  # warm-up
    walls = [simulate(params)[1] for _ in range(max(1, repeat))]
    wall = statistics.median(walls)
    steps = int(round(params.scenario.duration_s / params.scenario.control_dt_s))
    return {
        "scenario": "paper-attitude",
        "controller": "iasmc",
        "simulated_s": params.scenario.duration_s,
        "runs": len(walls),
        "wall_s": wall,
        "wall_s_min": min(walls),
        "wall_s_max": max(walls),
        "steps": steps,
        "steps_per_s": steps / wall,
        "physics_steps_per_s": steps * round(params.scenario.control_dt_s / params.scenario.physics_dt_s) / wall,
        "realtime_factor": params.scenario.duration_s / wall,
    }


def cmd_bench(args: argparse.Namespace) -> int:
    import os

    from sitl_iasmc import bench_link

    if args.repeat < 1:
        raise ParamError(f"--repeat must be >= 1 (got {args.repeat})")
    load = os.getloadavg()[0]
    if load > 0.5:
        print(
            f"bench: warning: the machine is busy (1-minute load {load:.1f}); these numbers mean little",
            file=sys.stderr,
        )
    result: dict[str, Any] = {}
    if args.what in ("sim", "all"):
        result["sim"] = bench_sim(args.repeat)
    if args.what in ("link", "all"):
        result["link"] = bench_link.bench_link()
    if args.json:
        print(json.dumps(result[args.what] if args.what != "all" else result, indent=2))
        return 0
    if "link" in result and "sim" not in result:
        print(bench_link.describe(result["link"]))
        return 0
    s = result["sim"]
    print(f"bench sim: paper-attitude, IASMC + EKF, {s['simulated_s']:.0f} s simulated, median of {s['runs']} runs")
    print(f"  wall {s['wall_s']:.3f} s (min {s['wall_s_min']:.3f}, max {s['wall_s_max']:.3f})")
    print(f"  {s['steps_per_s']:,.0f} control steps/s, {s['physics_steps_per_s']:,.0f} physics steps/s")
    print(f"  real-time factor {s['realtime_factor']:.1f}x")
    if "link" in result:
        print(bench_link.describe(result["link"]))
    return 0
