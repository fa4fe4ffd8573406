"""`sitl-iasmc stack betaflight`: a real flight stack's firmware flies our vehicle through the scenario."""

from __future__ import annotations

import argparse
import shutil
import sys

from sitl_iasmc.cli import common
from sitl_iasmc.cli.outputs import add_overwrite_arg

STACKS = ("betaflight",)


def register(sub) -> None:
    p = sub.add_parser(
        "stack",
        help="a real flight firmware (Betaflight's SITL, built here) flies our vehicle",
        description=(
            "Betaflight 4.6's SITL firmware, built once from the registry's `betaflight` source package "
            "(about a minute, cached under ~/.cache/sitl-iasmc), flies our plant, rotors, disturbance and sensors: "
            "configured over its CLI (ARM on AUX1, ANGLE mode, the mixer of airframe.frame, linear sticks), "
            "armed, then flown through the scenario's attitude reference as angle-mode sticks over its RC "
            "input, at half real time by default (the firmware is not lockstepped: its clock follows our "
            "timestamps; --speed). metrics.json comes from the plant's truth, "
            "as every flight's, with `stack` naming the firmware, its configuration and how real time held."
        ),
    )
    p.add_argument("stack", choices=STACKS, help="the firmware")
    common.add_param_args(p)
    p.add_argument("--duration", type=float, metavar="S", help="seconds to fly (default: the scenario's)")
    p.add_argument("--out", metavar="DIR", help="output folder (default: out/stack-betaflight)")
    add_overwrite_arg(p)
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    p.add_argument(
        "--gyropid-sync",
        action="store_true",
        help="fly the firmware built with SIMULATOR_GYROPID_SYNC (patched: its PID step once per state packet)",
    )
    p.add_argument(
        "--speed",
        type=float,
        default=0.5,
        metavar="X",
        help="simulated seconds per wall second (default: 0.5; 1 is real time). The firmware's clock follows our "
        "timestamps, so below 1 it gets more wall time per step, not less simulated time: on 2 cores real time "
        "leaves about a third of its replies late",
    )
    p.add_argument("--build-only", action="store_true", help="build (or find) the firmware and say where; fly nothing")
    p.set_defaults(func=run, stop_on_sigterm=True)


def run(args: argparse.Namespace) -> int:
    from sitl_iasmc.cli.outputs import OutputFolder, run_info, same_run, write_json
    from sitl_iasmc.params import ParamError
    from sitl_iasmc.stacks import StackError
    from sitl_iasmc.stacks.betaflight import build, flight

    def say(text: str) -> None:
        print(f"sitl-iasmc stack: {text}", flush=True)

    try:
        if args.build_only:
            print(build.firmware(("gyropid-sync",) if args.gyropid_sync else (), say=say))
            return 0
        if args.duration is not None:
            if not args.duration > 0:
                raise ParamError(f"--duration must be > 0 (got {args.duration:g})")
            args.overrides = [*args.overrides, f"scenario.duration_s={args.duration}"]
        if not 0.05 <= args.speed <= 2.0:
            raise ParamError(f"--speed must be within 0.05..2 (got {args.speed:g})")
        params = common.load(args)
        folder = OutputFolder(
            args.out or f"out/stack-{args.stack}",
            overwrite=args.overwrite,
            same=lambda f: same_run(f, getattr(args, "argv", []), flight.stack_params(params)),
        )
        out = folder.path
        folder.claim("firmware.log")
        sc = params.scenario
        say(
            f"flying {sc.name} seed {sc.seed} with Betaflight's firmware ({sc.duration_s:g} s at {args.speed:g}x real time)"
        )
        done = flight.fly(params, params.scenario.seed, out, say, sync=args.gyropid_sync, speed=args.speed)
    except StackError as exc:
        print(f"sitl-iasmc stack: error: {exc}", file=sys.stderr, flush=True)
        return 1
    from sitl_iasmc import metrics

    folder.claim("metrics.json", "params.json", "stack_record.npz")
    write_json(out / "metrics.json", metrics.document([done.run]))
    write_json(out / "params.json", run_info(flight.stack_params(params), getattr(args, "argv", [])))
    done.record.save(out / "stack_record.npz")
    if not args.no_figures:
        from groundstation.figures import stack_figures

        names = [
            "stack_angles.png",
            "stack_angle_errors.png",
            "stack_rates.png",
            "stack_motors.png",
            "stack_torques.png",
        ]
        folder.claim(*names)
        stack_figures(done.record, out, done.run["stack"]["firmware"])
    _print(done.run, out)
    st = done.run["stack"]
    if st["lost_at_s"] is not None:
        print(
            f"sitl-iasmc stack: error: Betaflight {st['lost_why']} at t = {st['lost_at_s']:.2f} s: the vehicle flew its own "
            f"failsafe (level, descending) to the end; results in {out}",
            file=sys.stderr,
            flush=True,
        )
        return 1
    if st["interrupted"]:
        raise common.Interrupted(f"flew {done.run['flight']['steps']} steps; results in {out}")
    return 0


def _print(run: dict, out) -> None:
    a, f, st = run["angles"], run["flight"], run["stack"]
    link = st["link"]
    width = shutil.get_terminal_size((100, 20)).columns
    lines = [
        f"{st['firmware']} flew {run['scenario']} seed {run['seed']}: {run['duration_s']:g} s, "
        + ("completed" if f["completed"] else "not completed")
        + (f", lost control at {f['lost_control_at_s']:.2f} s ({f['lost_control_by']})" if f["lost_control"] else ""),
        "  angle RMSE after 2 s [roll pitch yaw]: " + " ".join(f"{v:.3f}" for v in a["rmse_after_2s_deg"]) + " deg",
        "  max |angle error| after 2 s:           " + " ".join(f"{v:.3f}" for v in a["max_abs_after_2s_deg"]) + " deg",
        f"  at {st['speed']:g}x real time, {st['state_rate_hz']} state packets per simulated s: {link['motor_replies']} "
        f"of {link['state_packets']} answered in time ({link['missed_replies']} not), reply p50 "
        f"{link['reply_latency_us_p50']} us, p99 {link['reply_latency_us_p99']} us (wall), {link['deadline_misses']} "
        "late steps",
        f"  results: {out}",
    ]
    for line in lines:
        print(line[: max(width, 60)] if len(line) > width + 40 else line)
