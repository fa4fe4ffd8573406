"""Incremental nonlinear dynamic inversion (INDI) of the body rates, for sitl-iasmc.

E. J. J. Smeur, Q. P. Chu, G. C. H. E. de Croon, "Adaptive incremental nonlinear dynamic inversion for
attitude control of micro air vehicles", J. Guidance, Control, and Dynamics 39(3), 2016; as Paparazzi's
`stabilization_indi_simple`. Per axis, with J the inertia:

    nu    = w_dot_d + K (w_d - w)                    the angular acceleration wanted
    u     = u_f + J (nu - w_dot_f)                   the increment on the torque already acting
    w_f, u_f: the gyro rate and a model of the applied torque, through the same low-pass filter
    w_dot_f = (w_f - w_f_prev) / dt                  the filtered angular acceleration
    applied-torque model: first order, time constant tau, on the last command (the rotors' lag and delay)

Filtering the rate and the modelled torque alike keeps them in step, so the increment sees no lag of
its own (the synchronisation of Smeur et al.). Nothing of the vehicle's model is needed but J.
This file is the whole of what a user writes to add a controller: the section, the step, the spec.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sitl_iasmc.control.spec import Controller, gain
from sitl_iasmc.laws import law

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class IndiParams:
    """[indi]: the rate loop's gain, the filter and the actuator model."""

    rate_gain_per_s: Vec3 = gain(
        (28.0, 28.0, 16.0),
        unit="1/s",
        check="positive",
        doc="K: wanted angular acceleration per rate error",
        param=("INDI_K", 0.1, 500.0),
        tune=("K", 1.0, 300.0),
    )
    filter_cutoff_hz: float = gain(
        25.0,
        unit="Hz",
        check="positive",
        doc="low-pass cutoff of the rate and the modelled torque",
        param=("INDI_FC", 1.0, 200.0),
        tune=("cutoff", 2.0, 100.0),
    )
    actuator_time_constant_s: float = gain(
        0.008,
        unit="s",
        check="positive",
        doc="first-order model of how the applied torque follows the command",
        param=("INDI_TAU", 1e-4, 0.2),
        tune=("tau", 1e-3, 0.05),
    )


K, ALPHA, BETA = 0, 3, 4  # constants: gain; filter and actuator-model coefficients (from dt at each step)
FC, TAU = 3, 4
RATE_F, TORQUE_F, TORQUE_ACT, TORQUE_CMD, STARTED = 0, 3, 6, 9, 12  # the state


def constants(g: IndiParams, inertia: Vec3) -> list[float]:  # noqa: ARG001 - J comes with each step
    return [*g.rate_gain_per_s, g.filter_cutoff_hz, g.actuator_time_constant_s]


def initial(g: IndiParams) -> list[float]:  # noqa: ARG001
    return [0.0] * 13


@law
def first_order(y: float, x: float, a: float) -> float:
    return y + a * (x - y)


@law
def indi_axis(
    c,
    s,
    j: int,
    rate: float,
    rate_sp: float,
    rate_sp_dot: float,
    inertia: float,
    limit: float,
    dt: float,
    a_filter: float,
    a_act: float,
) -> tuple[float, float, bool]:
    """One axis: (torque, rate error, saturated); the state moves on by one step."""
    act = first_order(s[TORQUE_ACT + j], s[TORQUE_CMD + j], a_act)  # the torque acting now (model)
    rate_f = first_order(s[RATE_F + j], rate, a_filter)
    torque_f = first_order(s[TORQUE_F + j], act, a_filter)
    w_dot_f = (rate_f - s[RATE_F + j]) / dt if dt > 0.0 else 0.0
    e = rate_sp - rate
    nu = rate_sp_dot + c[K + j] * e
    u = torque_f + inertia * (nu - w_dot_f)
    torque = -limit if u < -limit else limit if u > limit else u
    s[RATE_F + j], s[TORQUE_F + j], s[TORQUE_ACT + j], s[TORQUE_CMD + j] = rate_f, torque_f, act, torque
    return torque, e, torque != u


@law
def indi_step(
    c, s, rate: Vec3, rate_sp: Vec3, rate_sp_dot: Vec3, inertia: Vec3, limit: Vec3, dt: float, saturation: Vec3
) -> tuple[Vec3, Vec3, tuple[bool, bool, bool]]:
    _ = saturation  # INDI integrates nothing: the allocator's cuts need no anti-windup
    if s[STARTED] == 0.0:  # the filter starts at the first rate measured
        s[RATE_F], s[RATE_F + 1], s[RATE_F + 2] = rate[0], rate[1], rate[2]
        s[STARTED] = 1.0
    a_filter = 1.0 - math.exp(-2.0 * math.pi * c[FC] * dt)
    a_act = 1.0 - math.exp(-dt / c[TAU])
    t0, e0, x0 = indi_axis(c, s, 0, rate[0], rate_sp[0], rate_sp_dot[0], inertia[0], limit[0], dt, a_filter, a_act)
    t1, e1, x1 = indi_axis(c, s, 1, rate[1], rate_sp[1], rate_sp_dot[1], inertia[1], limit[1], dt, a_filter, a_act)
    t2, e2, x2 = indi_axis(c, s, 2, rate[2], rate_sp[2], rate_sp_dot[2], inertia[2], limit[2], dt, a_filter, a_act)
    return (t0, t1, t2), (e0, e1, e2), (x0, x1, x2)


CONTROLLER = Controller(
    name="indi",
    params=IndiParams,
    state=(("rate_filtered", 3), ("torque_filtered", 3), ("torque_applied", 3), ("torque_command", 3), ("started", 1)),
    constants=constants,
    initial=initial,
    step=indi_step,
    summary="incremental nonlinear dynamic inversion of the rates (Smeur, Chu, de Croon 2016)",
    sliding="the rate error w_d - w (rad/s): INDI has no sliding surface",
)
