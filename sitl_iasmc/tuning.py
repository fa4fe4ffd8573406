"""The controller's parameters over MAVLink (component 191; names of at most 16 characters, all REAL32):
the outer loop, the inner loop of the controller that flies, and the torque limits. Each reads and
changes the gains only through the controller's gains API (FlightController.gains / set_gains /
set_torque_limit), so a PARAM_SET is validated like `--set` and takes effect at the next control step.
The vehicle's own (COM_OF_LOSS_T, stream rates) are in vehicle/parameters.py.
"""

from __future__ import annotations

from sitl_iasmc.param_server import Param

AXES = ("R", "P", "Y")  # roll, pitch, yaw (outer loop, torque limits)
RATES = ("P", "Q", "R")  # body rates p, q, r (inner loop)


def _gain(fc, section: str, field: str, index: int | None, name: str, lo: float, hi: float, doc: str) -> Param:
    """One gain (one axis of a 3-vector, or a scalar), read from and changed through fc's gains API."""

    def get() -> float:
        v = getattr(fc.gains(section), field)
        return float(v if index is None else v[index])

    def put(value: float) -> None:
        if index is None:
            fc.set_gains(section, **{field: value})
            return
        t = list(getattr(fc.gains(section), field))
        t[index] = value
        fc.set_gains(section, **{field: tuple(t)})

    return Param(name, get, put, lo, hi, doc)


# Per controller section: (parameter prefix, field, lo, hi, doc). Names are at most 16 characters.
RATE_LOOP_PARAMS = {
    "iasmc": [
        ("SM_LAM", "lambda_per_s", 0.01, 200.0, "sliding surface lambda (1/s)"),
        ("SM_PHI", "boundary_rad_s", 1e-4, 10.0, "boundary layer phi (rad/s)"),
        ("SM_GAM", "gamma", 0.0, 1000.0, "adaptation rate gamma"),
        ("SM_RHO", "rho", 0.0, 1000.0, "gain decay rho"),
        ("SM_KMAX", "k_max", 0.0, 1000.0, "gain bound k_max"),
    ],
    "smc": [  # the classical SMC under the same names: its surface, its boundary (0: sign) and fixed gain
        ("SM_LAM", "lambda_per_s", 0.01, 200.0, "sliding surface lambda (1/s)"),
        ("SM_PHI", "boundary_rad_s", 0.0, 10.0, "boundary layer phi (rad/s); 0: sign(s)"),
        ("SM_KMAX", "k", 0.0, 1000.0, "fixed switching gain k"),
    ],
    "pid": [
        ("PID_P", "kp_per_s", 0.0, 1000.0, "rate P (1/s)"),
        ("PID_I", "ki_per_s2", 0.0, 10000.0, "rate I (1/s^2)"),
        ("PID_D", "kd", 0.0, 10.0, "rate D"),
    ],
    "esmc": [  # the IASMC's surface and adaptive gain, and the extended state observer
        ("ES_LAM", "lambda_per_s", 0.01, 200.0, "sliding surface lambda (1/s)"),
        ("ES_PHI", "boundary_rad_s", 1e-4, 10.0, "boundary layer phi (rad/s)"),
        ("ES_GAM", "gamma", 0.0, 1000.0, "adaptation rate gamma"),
        ("ES_RHO", "rho", 0.0, 1000.0, "gain decay rho (1/s)"),
        ("ES_KMAX", "k_max", 0.0, 1000.0, "gain bound k_max (rad/s^2)"),
        ("ES_K0", "k_init", 0.0, 1000.0, "gain at start k_init (rad/s^2); the fixed k if gamma = rho = 0"),
        ("ES_WO", "observer_bandwidth_rad_s", 0.1, 2000.0, "observer bandwidth (rad/s)"),
    ],
}


def controller_params(fc) -> list[Param]:
    params = []
    for i, a in enumerate(AXES):
        params.append(_gain(fc, "outer_loop", "kp", i, f"OL_KP_{a}", 0.0, 50.0, "outer-loop P gain (1/s)"))
    for i, a in enumerate(AXES):
        params.append(_gain(fc, "outer_loop", "kd", i, f"OL_KD_{a}", 0.0, 20.0, "outer-loop D gain"))
    params.append(
        _gain(
            fc, "outer_loop", "rate_limit_deg_s", None, "OL_RATE_MAX", 10.0, 2000.0, "body-rate setpoint limit (deg/s)"
        )
    )
    section = fc.rate_loop.section
    for prefix, field, lo, hi, doc in RATE_LOOP_PARAMS.get(section, []):
        for i, r in enumerate(RATES):
            params.append(_gain(fc, section, field, i, f"{prefix}_{r}", lo, hi, doc))
    for i, a in enumerate(AXES):
        # with `torques` output the configured limit is the output's scale: the loop may not exceed it
        hi = fc.output_torque_scale_nm[i] if fc.output == "torques" else 10.0
        params.append(_torque_limit(fc, i, f"CTL_TAU_{a}", hi))
    return params


def _torque_limit(fc, index: int, name: str, hi: float) -> Param:
    def put(value: float) -> None:
        t = list(fc.torque_limit_nm)
        t[index] = value
        fc.set_torque_limit(tuple(t))

    return Param(name, lambda: fc.torque_limit_nm[index], put, 1e-4, hi, "torque output limit (N m)")
