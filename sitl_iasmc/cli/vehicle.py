"""`sitl-iasmc vehicle` (also `python -m vehicle`): the simulated quadrotor behind a PX4-like MAVLink face."""

from __future__ import annotations

import argparse

from sitl_iasmc.cli import common


def register(sub) -> None:
    p = sub.add_parser(
        "vehicle",
        help="the simulated quadrotor behind a PX4-like MAVLink face",
        description="The vehicle process: plant + sensors + PX4-like autopilot rules over MAVLink 2.",
    )
    common.add_param_args(p)
    p.add_argument(
        "--offboard",
        default=common.VEHICLE_OFFBOARD_URL,
        metavar="URL",
        help=f"where the companion controller listens (default: {common.VEHICLE_OFFBOARD_URL}, as PX4 SITL)",
    )
    p.add_argument(
        "--gcs",
        default=common.VEHICLE_GCS_URL,
        metavar="URL|none",
        help=f"ground station (default: {common.VEHICLE_GCS_URL})",
    )
    mode = p.add_mutually_exclusive_group()
    mode.add_argument(
        "--lockstep", dest="lockstep", action="store_true", default=True, help="advance only on each answer (default)"
    )
    mode.add_argument(
        "--realtime", dest="lockstep", action="store_false", help="physics on the wall clock, latest command held"
    )
    p.add_argument(
        "--output",
        default="motors",
        choices=("motors", "torques"),
        help="how SET_ACTUATOR_CONTROL_TARGET controls are read (default: motors); "
        "SET_ATTITUDE_TARGET (the controller's attitude-target) is always accepted",
    )
    p.add_argument(
        "--duration", type=float, metavar="S", help="seconds to fly (default: the scenario's; 0: until stopped)"
    )
    p.add_argument("--out", metavar="DIR", help="write vehicle_record.npz and a truth-only metrics.json here")
    p.add_argument(
        "--overwrite", action="store_true", help="with --physics-for: replace an earlier flight's results in --out"
    )
    p.add_argument(
        "--physics-for",
        choices=PHYSICS_FOR,
        metavar="STACK",
        help="be another flight stack's simulator instead: betaflight (its SITL's UDP 9003/9002, your firmware "
        "and RC), px4 (its simulator MAVLink API, TCP 4560 + instance; airframe.frame x, as none_iris) or ardupilot "
        "(its JSON backend, UDP 9002 + 10 x instance); the stack's firmware is the flight controller "
        "(`stack betaflight` starts, arms and flies Betaflight's itself)",
    )
    p.add_argument(
        "--instance", type=int, default=0, metavar="N", help="with --physics-for: the stack's instance (default: 0)"
    )
    p.add_argument(
        "--bind",
        default="127.0.0.1",
        metavar="ADDR",
        help="with --physics-for px4|ardupilot: the address to listen on (default: 127.0.0.1; 0.0.0.0 in a container)",
    )
    common.add_signing_arg(p)
    common.add_health_arg(p)
    common.add_verbose_arg(p)
    p.set_defaults(func=run)


PHYSICS_FOR = ("betaflight", "px4", "ardupilot")


def run(args: argparse.Namespace) -> int:
    if args.physics_for:
        return _physics_for(args)
    from sitl_iasmc.cli.outputs import out_dir
    from sitl_iasmc.link.endpoint import EndpointError
    from vehicle.runner import VehicleOptions, VehicleProcess

    common.setup_logging(args.verbose)
    params = common.load(args)
    common.nonneg(args.duration, "--duration")
    opts = VehicleOptions(
        common.url(args.offboard, "--offboard"),
        common.url(args.gcs, "--gcs", optional=True),
        args.lockstep,
        args.output,
        out_dir(args.out) if args.out else None,
        args.duration,
        signing_key=common.signing_key(args.signing_key),
        health_url=common.url(args.health, "--health", optional=True),
    )
    try:
        return VehicleProcess(params, opts).run()
    except EndpointError as exc:
        raise common.LinkSetupError(str(exc)) from None


def _physics_for(args: argparse.Namespace) -> int:
    """The vehicle as another stack's simulator until the flight ends; then its record and metrics."""
    import json
    import sys

    from sitl_iasmc import metrics
    from sitl_iasmc.cli.outputs import OutputFolder, run_info, write_json
    from sitl_iasmc.params import ParamError
    from sitl_iasmc.stacks import StackError, simulators

    if not 0 <= args.instance <= 99:
        raise ParamError(f"--instance must be 0..99 (got {args.instance})")
    if args.duration is not None:
        common.nonneg(args.duration, "--duration")
        args.overrides = [*args.overrides, f"scenario.duration_s={args.duration}"]
    params = simulators.stack_params(args.physics_for, common.load(args))
    folder = OutputFolder(args.out, overwrite=args.overwrite) if args.out else None

    def say(text: str) -> None:
        print(f"sitl-iasmc vehicle: {text}", file=sys.stderr, flush=True)

    try:
        sim = simulators.make(args.physics_for, params, params.scenario.seed, args.instance, say, args.bind)
        try:
            sim.serve()
        except KeyboardInterrupt:
            say("interrupted")
        if not len(sim.recorder):
            raise StackError(f"{args.physics_for} never armed: no flight to write ({sim.ended or 'stopped'})")
        rec, run = sim.results()
    except StackError as exc:
        print(f"sitl-iasmc vehicle: error: {exc}", file=sys.stderr)
        return 1
    say(f"flight ended ({run['stack']['ended_by']}): {run['flight']['steps']} steps")
    if folder is not None:
        out = folder.path
        folder.claim("metrics.json", "params.json", "stack_record.npz")
        write_json(out / "metrics.json", metrics.document([run]))
        write_json(out / "params.json", run_info(params, getattr(args, "argv", [])))
        rec.save(out / "stack_record.npz")
        say(f"wrote {out}")
    else:
        print(json.dumps(run["angles"]))
    return 0
