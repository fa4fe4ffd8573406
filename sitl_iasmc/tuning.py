"""The parameters each process exposes over MAVLink (names of at most 16 characters, all REAL32).

Controller (component 191): the outer loop, the IASMC (or PID) inner loop and the torque limits.
Vehicle (component 1): COM_OF_LOSS_T and the ground-station stream rates. A PARAM_SET takes effect at
the next control step.
"""

from __future__ import annotations

import dataclasses
import math

from sitl_iasmc.param_server import Param, tuple_param

AXES = ("R", "P", "Y")  # roll, pitch, yaw (outer loop, torque limits)
RATES = ("P", "Q", "R")  # body rates p, q, r (inner loop)


def _params_field(owner, field: str, index: int, name: str, lo: float, hi: float, doc: str) -> Param:
    """One element of a 3-tuple field of the frozen `owner.params` dataclass, replaced on set."""

    def get() -> float:
        return getattr(owner.params, field)[index]

    def put(v: float) -> None:
        t = list(getattr(owner.params, field))
        t[index] = v
        owner.params = dataclasses.replace(owner.params, **{field: tuple(t)})

    return Param(name, get, put, lo, hi, doc)


def controller_params(fc) -> list[Param]:
    out = fc.outer
    params = []
    for i, a in enumerate(AXES):
        params.append(tuple_param(f"OL_KP_{a}", out, "kp", i, 0.0, 50.0, "outer-loop P gain (1/s)"))
    for i, a in enumerate(AXES):
        params.append(tuple_param(f"OL_KD_{a}", out, "kd", i, 0.0, 20.0, "outer-loop D gain"))
    params.append(
        Param(
            "OL_RATE_MAX",
            lambda: math.degrees(out.rate_limit),
            lambda v: setattr(out, "rate_limit", math.radians(v)),
            10.0,
            2000.0,
            "body-rate setpoint limit (deg/s)",
        )
    )
    loop = fc.rate_loop
    if fc.name in ("iasmc", "smc"):
        fields = [
            ("SM_LAM", "lambda_per_s", 0.01, 200.0, "sliding surface lambda (1/s)"),
            ("SM_PHI", "boundary_rad_s", 1e-4, 10.0, "boundary layer phi (rad/s)"),
            ("SM_GAM", "gamma", 0.0, 1000.0, "adaptation rate gamma"),
            ("SM_RHO", "rho", 0.0, 1000.0, "gain decay rho"),
            ("SM_KMAX", "k_max", 0.0, 1000.0, "gain bound k_max"),
        ]
    else:
        fields = [
            ("PID_P", "kp_per_s", 0.0, 1000.0, "rate P (1/s)"),
            ("PID_I", "ki_per_s2", 0.0, 10000.0, "rate I (1/s^2)"),
            ("PID_D", "kd", 0.0, 10.0, "rate D"),
        ]
    for prefix, field, lo, hi, doc in fields:
        for i, r in enumerate(RATES):
            params.append(_params_field(loop, field, i, f"{prefix}_{r}", lo, hi, doc))
    for i, a in enumerate(AXES):
        params.append(tuple_param(f"CTL_TAU_{a}", loop, "limit", i, 1e-4, 10.0, "torque output limit (N m)"))
    return params
