"""The controller's parameters over MAVLink (component 191; names of at most 16 characters, all REAL32):
the outer loop, the inner loop of the controller that flies, and the torque limits. Each reads and
changes the gains only through the controller's gains API (FlightController.gains / set_gains /
set_torque_limit), so a PARAM_SET is validated like `--set` and takes effect at the next control step.
The vehicle's own (COM_OF_LOSS_T, stream rates) are in vehicle/parameters.py.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import get_origin, get_type_hints

from sitl_iasmc.param_server import Param
from sitl_iasmc.params import LazyMapping


def _hints(cls: type):
    hints = get_type_hints(cls)
    return [(f, hints[f.name]) for f in dataclasses.fields(cls)]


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


def _protocol_keys(section: str) -> list[tuple[str, str, float, float, str]]:
    """(parameter prefix, field, lo, hi, doc) of a controller's section, from its spec's `gain(param=...)`."""
    from sitl_iasmc.control import registry

    out = []
    for f in dataclasses.fields(registry.get(section).params):
        p = f.metadata.get("param")
        if p is not None:
            unit = f.metadata.get("unit", "")
            out.append((p.prefix, f.name, p.lo, p.hi, f.metadata.get("doc", "") + (f" ({unit})" if unit else "")))
    return out


def _controller_names() -> tuple[str, ...]:
    from sitl_iasmc.control import registry

    return registry.names()


RATE_LOOP_PARAMS: Mapping[str, list[tuple[str, str, float, float, str]]] = LazyMapping(
    _controller_names, _protocol_keys
)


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
    vectors = {f.name: get_origin(t) is tuple for f, t in _hints(fc.rate_loop.spec.params)}
    for prefix, field, lo, hi, doc in RATE_LOOP_PARAMS[section]:
        if not vectors[field]:
            params.append(_gain(fc, section, field, None, prefix, lo, hi, doc))
            continue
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
