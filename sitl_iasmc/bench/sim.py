"""`sitl-iasmc bench sim`: the in-process paper-attitude flight (IASMC, EKF in the loop), timed."""

from __future__ import annotations

import argparse
import dataclasses
import statistics
from typing import Any

HELP = "the in-process paper-attitude run with the EKF"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--repeat",
        type=_at_least_one,
        default=5,
        metavar="N",
        help="timed runs of bench sim; the median is reported (default: 5)",
    )


def _at_least_one(text: str) -> int:
    n = int(text)
    if n < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1 (got {n})")
    return n


def run(args: argparse.Namespace) -> dict[str, Any]:
    return bench_sim(args.repeat)


def bench_sim(repeat: int) -> dict[str, Any]:
    """Median of `repeat` timed in-process paper-attitude runs (IASMC, EKF in the loop), after a warm-up."""
    from sitl_iasmc.params import load_params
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


def describe(s: dict[str, Any]) -> str:
    return "\n".join(
        [
            f"bench sim: paper-attitude, IASMC + EKF, {s['simulated_s']:.0f} s simulated, median of {s['runs']} runs",
            f"  wall {s['wall_s']:.3f} s (min {s['wall_s_min']:.3f}, max {s['wall_s_max']:.3f})",
            f"  {s['steps_per_s']:,.0f} control steps/s, {s['physics_steps_per_s']:,.0f} physics steps/s",
            f"  real-time factor {s['realtime_factor']:.1f}x",
        ]
    )
