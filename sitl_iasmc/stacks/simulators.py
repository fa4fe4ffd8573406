"""`vehicle --physics-for STACK`: which simulator serves which stack, and the scenario as it flies it."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

from sitl_iasmc.params import Params


def stack_params(stack: str, params: Params) -> Params:
    """The scenario at the stack's step: PX4's 250 Hz sensors; ArduPilot's frame rate is its own (each
    servo packet asks for one step), ours the physics step."""
    from sitl_iasmc.stacks import ardupilot, px4

    if stack == "betaflight":
        return params  # (its flight sets its own step: stacks/betaflight/flight.stack_params)
    dt = {"px4": px4.SENSOR_DT_S, "ardupilot": ardupilot.STEP_S}[stack]
    return params.replace(scenario=dataclasses.replace(params.scenario, control_dt_s=dt))


def make(stack: str, params: Params, seed: int, instance: int, say: Callable[[str], None], bind: str = "127.0.0.1"):
    from sitl_iasmc.stacks import ardupilot, px4

    if stack == "px4":
        return px4.Px4Simulator(params, seed, instance, say, bind)
    if stack == "betaflight":
        from sitl_iasmc.stacks.betaflight.flight import BetaflightPhysics

        return BetaflightPhysics(params, seed, instance, say, bind)
    return ardupilot.ArduPilotPhysics(params, seed, instance, say, bind)
