"""The companion controller's step, written once: CPython runs it for one flight, numba for N.

One IMU sample (and the attitude measurement, when one came) in, one rotor command out:

    gap handling -> estimator predict/update -> gyro-only baseline -> bias-corrected rates
    -> feedback (estimate or truth) -> reference -> outer PD, w_dot_d -> rate loop -> thrust -> mixer

`FlightController` (control/pipeline.py: the scalar engine and the controller process) and the fleet
kernel (fleet/kernel.py) both call `control_step`. What differs is only how it reaches the rate loop
and the estimator: four calls, `rate_step`, `est_predict`, `est_update`, `est_output`. In Python they
are this module's own (the controller's spec on lists; the estimator object, filterpy's EKF for the
EKF); `compiled()` gives a copy of the step calling the fleet's dispatch (fleet/dispatch.py) instead,
which numba compiles into the kernel.

The step reads its constants from one row of floats (`C_*`) and one of integers (`I_*`), built by
`controller_row` from a FlightController; the fleet's vehicle rows continue these columns
(fleet/constants.py). Its own state is `cs` (floats, `CS_*`) and `ci` (integers, `CI_*`); the rate
loop's and the estimator's state are theirs.
"""

from __future__ import annotations

import math
import types
from typing import Any

from sitl_iasmc.allocation import allocate, apply4, saturation_direction
from sitl_iasmc.control.outer import attitude_pd, rate_sp_difference
from sitl_iasmc.control.spec import MAX_CONSTANTS, MAX_STATE
from sitl_iasmc.estimation.gyro_only import gyro_integration
from sitl_iasmc.estimation.spec import MAX_CONSTANTS as EST_CONSTANTS
from sitl_iasmc.estimation.spec import MAX_STATE as EST_STATE
from sitl_iasmc.frames import Vec3, body_rates_dot
from sitl_iasmc.laws import law
from sitl_iasmc.reference import harmonic_axis

MAX_GAP_S = 0.1  # samples lost for longer are a gap, not one long step to integrate across


class Columns:
    """Consecutive named column blocks; `take(name, width)` returns the block's first index."""

    def __init__(self, start: int = 0) -> None:
        self.width = start
        self.names: dict[str, tuple[int, int]] = {}

    def take(self, name: str, width: int = 1) -> int:
        start = self.width
        self.names[name] = (start, width)
        self.width += width
        return start


FLOATS, INTS = Columns(), Columns()
C_NOMINAL_DT = FLOATS.take("nominal_dt")
C_REF = FLOATS.take("reference", 27)  # axis-major: 3 harmonics x (amplitude rad, frequency, phase)
C_KP, C_KD, C_RATE_LIMIT = FLOATS.take("kp", 3), FLOATS.take("kd", 3), FLOATS.take("rate_limit")
C_LIMIT = FLOATS.take("torque_limit", 3)
C_CTL_INERTIA = FLOATS.take("controller_inertia", 3)  # what the controller believes (the plant's may differ)
C_FORWARD, C_INVERSE = FLOATS.take("forward", 16), FLOATS.take("inverse", 16)  # the controller's mixer
C_SQ_MIN, C_SQ_MAX, C_HOVER_N = FLOATS.take("sq_min"), FLOATS.take("sq_max"), FLOATS.take("hover_thrust")
# the estimator's own (sitl_iasmc/estimation/spec.py) and the rate loop's (sitl_iasmc/control/spec.py):
# their constants, and their state at the start of a flight
C_EST, C_EST0 = FLOATS.take("estimator_constants", EST_CONSTANTS), FLOATS.take("estimator_state0", EST_STATE)
C_RL, C_RL0 = FLOATS.take("rate_loop_constants", MAX_CONSTANTS), FLOATS.take("rate_loop_state0", MAX_STATE)
N_FLOATS = FLOATS.width
# I_CONTROLLER, I_ESTIMATOR: their index in the kernel's dispatch (fleet/compose.py); I_GAIN_AT: where
# the rate loop's state holds the telemetry's gain (-1: none)
I_CONTROLLER, I_GAIN_AT, I_FEEDFORWARD, I_NUMERIC_RATE_SP_DOT, I_USE_TRUTH, I_ESTIMATOR = (
    INTS.take(n) for n in ("controller", "gain_at", "feedforward", "numeric_rate_sp_dot", "use_truth", "estimator")
)
N_INTS = INTS.width

# the step's own state: floats (gyro-only attitude, the allocator's last saturation, the last w_d) and
# integers (gyro-only started, the last sample's time in us or -1, a last w_d present)
CS_GYRO, CS_SAT, CS_LAST_SP, N_CS = 0, 3, 6, 9
CI_GYRO_INIT, CI_LAST_US, CI_LAST_SP, N_CI = 0, 1, 2, 3


def initial_state() -> tuple[list[float], list[int]]:
    """(cs, ci) at the start of a flight."""
    ci = [0] * N_CI
    ci[CI_LAST_US] = -1
    return [0.0] * N_CS, ci


# --- the four calls into the rate loop and the estimator, as Python runs them ---------------------------
# `kind` is the controller's spec here (its number in the kernel's dispatch there); the estimator's
# state `s` is its scalar object (estimation/spec.make).


def rate_step(kind, c, s, rate, rate_sp, rate_sp_dot, inertia, limit, dt, saturation):
    return kind.step(c, s, rate, rate_sp, rate_sp_dot, inertia, limit, dt, saturation)


def est_predict(kind, c, s, w, gyro, dt):  # noqa: ARG001
    s.predict(gyro, dt)


def est_update(kind, c, s, w, euler):  # noqa: ARG001
    s.update(euler)


def est_output(kind, c, s):  # noqa: ARG001
    return s.euler, s.bias


# --- small laws on rows ------------------------------------------------------------------------------


@law
def v3(a, j: int) -> Vec3:
    return (a[j], a[j + 1], a[j + 2])


@law
def put3(a, j: int, v) -> None:
    a[j], a[j + 1], a[j + 2] = v[0], v[1], v[2]


@law
def m4(a, j: int):
    return (
        (a[j], a[j + 1], a[j + 2], a[j + 3]),
        (a[j + 4], a[j + 5], a[j + 6], a[j + 7]),
        (a[j + 8], a[j + 9], a[j + 10], a[j + 11]),
        (a[j + 12], a[j + 13], a[j + 14], a[j + 15]),
    )


@law
def reference_at(t: float, c, at: int):
    """(eta_d, eta_dot_d, eta_ddot_d) at t of the harmonic reference in c[at : at + 27]."""
    ax0 = harmonic_axis(t, (v3(c, at), v3(c, at + 3), v3(c, at + 6)))
    ax1 = harmonic_axis(t, (v3(c, at + 9), v3(c, at + 12), v3(c, at + 15)))
    ax2 = harmonic_axis(t, (v3(c, at + 18), v3(c, at + 21), v3(c, at + 24)))
    return (ax0[0], ax1[0], ax2[0]), (ax0[1], ax1[1], ax2[1]), (ax0[2], ax1[2], ax2[2])


@law
def tilt_compensated_thrust(hover_n: float, phi: float, theta: float) -> float:
    """U1 = m g / (cos phi cos theta), the tilt factor kept above 0.5."""
    tilt = math.cos(phi) * math.cos(theta)
    return hover_n / max(tilt, 0.5)


# --- the step ----------------------------------------------------------------------------------------


def control_step(
    c, ic, cs, ci, kind, rl_c, rl_s, ekind, est_c, est_s, w, t_us, gyro, has_att, att, use_truth, truth_euler, hover_n
):
    """One control step at t_us on a gyro sample (rad/s, as received) and, if `has_att`, the attitude
    measurement `att` (rad).

    c, ic: the controller's rows; cs, ci: the step's state (updated); kind, rl_c, rl_s: the rate loop
    and its constants and state; ekind, est_c, est_s, w: the estimator, its constants, state and
    scratch; truth_euler: the attitude fed back if `use_truth` (else the estimate); hover_n: the
    thrust the tilt compensation scales (the hover thrust, or the failsafe's).

    Returns (euler fed back, estimated euler, estimated bias, rate_meas, eta_d, eta_dot_d, eta_ddot_d,
    w_d, w_dot_d, torque, sliding, saturated, thrust, rotor speeds squared)."""
    last_us = ci[CI_LAST_US]
    dt = c[C_NOMINAL_DT] if last_us < 0 else (t_us - last_us) * 1e-6
    dt = min(dt, MAX_GAP_S)
    ci[CI_LAST_US] = t_us
    if last_us >= 0:
        est_predict(ekind, est_c, est_s, w, gyro, dt)
        put3(cs, CS_GYRO, gyro_integration(v3(cs, CS_GYRO), gyro, dt))
    if has_att:
        est_update(ekind, est_c, est_s, w, att)
        if ci[CI_GYRO_INIT] == 0:
            put3(cs, CS_GYRO, att)
            ci[CI_GYRO_INIT] = 1
    euler_est, bias = est_output(ekind, est_c, est_s)
    rate_meas = (gyro[0] - bias[0], gyro[1] - bias[1], gyro[2] - bias[2])
    euler = truth_euler if use_truth else euler_est
    eta_d, eta_dot_d, eta_ddot_d = reference_at(t_us * 1e-6, c, C_REF)
    feedforward = ic[I_FEEDFORWARD] == 1
    rate_sp, _ = attitude_pd(euler, rate_meas, eta_d, eta_dot_d, v3(c, C_KP), v3(c, C_KD), feedforward, c[C_RATE_LIMIT])
    if ic[I_NUMERIC_RATE_SP_DOT] == 0 or ci[CI_LAST_SP] == 0 or dt <= 0.0:
        rate_sp_dot = body_rates_dot(eta_d, eta_dot_d, eta_ddot_d) if feedforward else (0.0, 0.0, 0.0)
    else:
        rate_sp_dot = rate_sp_difference(rate_sp, v3(cs, CS_LAST_SP), dt)
    put3(cs, CS_LAST_SP, rate_sp)
    ci[CI_LAST_SP] = 1
    # the rate loop hears the allocator's saturation of the last step, as PX4's rate controller does
    sat = v3(cs, CS_SAT)
    torque, sliding, saturated = rate_step(
        kind, rl_c, rl_s, rate_meas, rate_sp, rate_sp_dot, v3(c, C_CTL_INERTIA), v3(c, C_LIMIT), dt, sat
    )
    thrust = tilt_compensated_thrust(hover_n, euler[0], euler[1])
    wanted = (thrust, torque[0], torque[1], torque[2])
    sq = allocate(m4(c, C_INVERSE), wanted, c[C_SQ_MIN], c[C_SQ_MAX])
    applied = apply4(m4(c, C_FORWARD), sq)
    for j in range(3):
        cs[CS_SAT + j] = saturation_direction(wanted[j + 1], applied[j + 1])
    return (
        euler,
        euler_est,
        bias,
        rate_meas,
        eta_d,
        eta_dot_d,
        eta_ddot_d,
        rate_sp,
        rate_sp_dot,
        torque,
        sliding,
        saturated,
        thrust,
        sq,
    )


def compiled(rate_step_, est_predict_, est_update_, est_output_):
    """`control_step` calling these four (the fleet's dispatch) instead of Python's, for numba."""
    from numba.extending import register_jitable

    bound = dict(
        control_step.__globals__,
        rate_step=rate_step_,
        est_predict=est_predict_,
        est_update=est_update_,
        est_output=est_output_,
    )
    return register_jitable(types.FunctionType(control_step.__code__, bound, "control_step"))


# --- the rows, from a FlightController ---------------------------------------------------------------


def controller_row(fc: Any, kinds: tuple[tuple[str, ...], tuple[str, ...]] | None = None) -> tuple[list, list]:
    """(floats, ints) of the controller `fc` (a FlightController), the constants of `control_step`.
    `kinds`: the kernel's dispatch order of controllers and estimators (fleet/compose.py); without it
    the indices are 0."""
    c, i = [0.0] * N_FLOATS, [0] * N_INTS
    c[C_NOMINAL_DT] = fc.nominal_dt
    c[C_REF : C_REF + 27] = [v for axis in fc.reference.axes for h in axis for v in h]
    outer, loop, mixer = fc.outer, fc.rate_loop, fc.mixer
    c[C_KP : C_KP + 3], c[C_KD : C_KD + 3], c[C_RATE_LIMIT] = outer.kp, outer.kd, outer.rate_limit
    c[C_LIMIT : C_LIMIT + 3] = loop.limit
    c[C_CTL_INERTIA : C_CTL_INERTIA + 3] = loop.inertia
    c[C_FORWARD : C_FORWARD + 16] = [v for row in mixer.forward for v in row]
    c[C_INVERSE : C_INVERSE + 16] = [v for row in mixer.inverse for v in row]
    c[C_SQ_MIN], c[C_SQ_MAX] = mixer.speed_sq_min, mixer.speed_sq_max
    af = fc.params.airframe
    c[C_HOVER_N] = af.mass_kg * af.gravity_m_s2
    est = fc.estimator_spec
    est_c, est_s = list(est.constants(fc.params)), list(est.initial(fc.params))
    if len(est_c) > EST_CONSTANTS or len(est_s) > EST_STATE:
        raise ValueError(
            f"estimator {est.name} has {len(est_c)} constants and {len(est_s)} states; "
            f"the fleet takes {EST_CONSTANTS} and {EST_STATE}"
        )
    c[C_EST : C_EST + len(est_c)] = est_c
    c[C_EST0 : C_EST0 + len(est_s)] = est_s
    spec = loop.spec
    if len(loop.constants) > MAX_CONSTANTS:
        raise ValueError(f"controller {spec.name} has {len(loop.constants)} constants; the fleet takes {MAX_CONSTANTS}")
    c[C_RL : C_RL + len(loop.constants)] = loop.constants
    initial = spec.initial(loop.gains)
    c[C_RL0 : C_RL0 + len(initial)] = initial
    ctl_kinds, est_kinds = kinds or ((spec.name,), (est.name,))
    i[I_CONTROLLER] = ctl_kinds.index(spec.name)
    i[I_ESTIMATOR] = est_kinds.index(est.name)
    i[I_GAIN_AT] = spec.state_blocks[spec.gain_block][0] if spec.gain_block else -1
    i[I_FEEDFORWARD] = int(outer.feedforward)
    i[I_NUMERIC_RATE_SP_DOT] = int(outer.rate_sp_dot_mode == "numeric")
    i[I_USE_TRUTH] = int(fc.use_truth)
    return c, i
