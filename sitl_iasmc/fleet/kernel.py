"""The fleet kernel: K control steps of N vehicle + controller pairs, compiled by numba.

Each step of each vehicle is the scalar loop of `sitl_iasmc.sim.simulate`, statement for statement:
sense (truth, gyro, attitude measurement when due), float32 wire rounding, the controller's step (EKF,
gyro-only integrator, reference, outer PD, rate loop, allocation), float32 rounding of the command,
actuation behind the transport delay, and the physics substeps (rotor lag, mixer, disturbance, RK4).
The arithmetic is the laws' (sitl_iasmc/laws.py), compiled from the same source the scalar engine runs.

The rate loop and the estimator are their specs' own functions (sitl_iasmc/control/spec.py,
sitl_iasmc/estimation/spec.py), called through fleet/dispatch.py. The EKF's are filterpy's arithmetic
through the same BLAS and LAPACK routines (estimation/ekf_spec.py), so they give filterpy's bits.
The accelerometer and magnetometer are not simulated: nothing downstream reads them, and their noise
streams are their own, so leaving them out changes no other number.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from sitl_iasmc import layout
from sitl_iasmc.allocation import allocate, apply4, saturation_direction
from sitl_iasmc.control.outer import attitude_pd, rate_sp_difference
from sitl_iasmc.control.pipeline import MAX_GAP_S, tilt_compensated_thrust
from sitl_iasmc.control.spec import MAX_CONSTANTS, MAX_STATE
from sitl_iasmc.divergence import lost
from sitl_iasmc.estimation.gyro_only import gyro_integration
from sitl_iasmc.estimation.spec import MAX_SCRATCH
from sitl_iasmc.estimation.spec import MAX_STATE as EST_STATE
from sitl_iasmc.fleet import (
    dispatch,
    jit,  # noqa: F401 - registers the laws and the cache before anything compiles
)
from sitl_iasmc.fleet.constants import (
    C_ATT_SIGMA,
    C_CTL_INERTIA,
    C_DIST_SIGMA,
    C_DRAG,
    C_EST,
    C_FORWARD,
    C_GM_A,
    C_GM_B,
    C_GRAVITY,
    C_GYRO_BIAS,
    C_GYRO_SIGMA,
    C_HOVER_N,
    C_INERTIA,
    C_INVERSE,
    C_KD,
    C_KP,
    C_LIMIT,
    C_MASS,
    C_MOTOR_TAU,
    C_NOMINAL_DT,
    C_PLANT_FORWARD,
    C_PLANT_SQ_MAX,
    C_PLANT_SQ_MIN,
    C_RATE_LIMIT,
    C_REF,
    C_RL,
    C_SQ_MAX,
    C_SQ_MIN,
    C_WALK_STEP,
    I_ATT_PERIOD_US,
    I_CONTROLLER,
    I_DELAY_US,
    I_DISTURBANCE,
    I_ESTIMATOR,
    I_FEEDFORWARD,
    I_GAIN_AT,
    I_MOTOR_LAG,
    I_NUMERIC_RATE_SP_DOT,
    I_USE_TRUTH,
)
from sitl_iasmc.frames import body_rates_dot, quat_to_euler
from sitl_iasmc.reference import harmonic_axis
from vehicle.disturbance import gauss_markov_step, scaled3
from vehicle.plant import rk4_step
from vehicle.rotors import motor_lag, squares4
from vehicle.sensors import add3, attitude_reading, gyro_reading, noisy3

jit_options = {"cache": True, "nogil": True, "error_model": "numpy"}

# The rate loops this kernel flies, in the order of their I_CONTROLLER index, and the one function that
# steps any of them (fleet/dispatch.py): the kernel of the built-in controllers unless fleet/compose.py
# is building one for another set.
KINDS = dispatch.composing()
rate_step = dispatch.rate_step(KINDS)
est_predict, est_update, est_output = dispatch.estimator_steps(KINDS)

# --- state layouts -----------------------------------------------------------------------------------
# vehicle floats: plant state, applied wrench, rotor target and speeds, disturbance, gyro drift
VS_X, VS_WRENCH, VS_TARGET, VS_SPEEDS, VS_DIST, VS_DRIFT, N_VS = 0, 13, 17, 21, 25, 28, 31
# vehicle ints: next attitude sample (us), rotor queue head and length, diverged at step (-1: never)
VI_ATT_NEXT, VI_Q_HEAD, VI_Q_LEN, VI_DIVERGED, N_VI = 0, 1, 2, 3, 4
# controller floats: gyro-only attitude, saturation, last w_d, the rate loop's state, the estimator's
CS_GYRO, CS_SAT, CS_LAST_SP, CS_RL = 0, 3, 6, 9
CS_EST = CS_RL + MAX_STATE
N_CS = CS_EST + EST_STATE
# controller ints: gyro-only initialised, last sample time (-1: none), last w_d present
CI_GYRO_INIT, CI_LAST_US, CI_LAST_SP, N_CI = 0, 1, 2, 3
# noise streams drawn by the kernel (each vehicle's read position per stream)
NZ_DIST, NZ_GYRO, NZ_WALK, NZ_ATT, N_NZ = 0, 1, 2, 3, 4

# The record row (one per control step): the flight record's columns, in the order of the one table
# that defines them (sitl_iasmc/layout.py: the vehicle's, then the controller's).
RECORD_COLUMNS = tuple(layout.VEHICLE.record_columns.items()) + tuple(
    (name, width) for name, width in layout.CONTROLLER.record_columns.items() if name != "t_s"
)
_offsets = {}
_o = 0
for _name, _w in RECORD_COLUMNS:
    _offsets[_name] = _o
    _o += _w
RECORD_WIDTH = _o
O_T, O_ETA_TRUE, O_BIAS_TRUE, O_RATE_TRUE = (
    _offsets["t_s"],
    _offsets["eta_true"],
    _offsets["bias_true"],
    _offsets["rate_true"],
)
O_TORQUE_APPLIED, O_THRUST_APPLIED = _offsets["torque_applied"], _offsets["thrust_applied"]
O_ETA_D, O_ETA_FB, O_ETA_EKF, O_ETA_GYRO = (
    _offsets["eta_d"],
    _offsets["eta_fb"],
    _offsets["eta_ekf"],
    _offsets["eta_gyro"],
)
O_BIAS_EKF, O_RATE_D, O_RATE_MEAS = _offsets["bias_ekf"], _offsets["rate_d"], _offsets["rate_meas"]
O_TORQUE_CMD, O_SLIDING, O_GAIN, O_SATURATED = (
    _offsets["torque_cmd"],
    _offsets["sliding"],
    _offsets["gain"],
    _offsets["saturated"],
)
assert len(_offsets) == 17, f"the kernel writes 17 record columns; layout.py has {sorted(_offsets)}"


# --- small helpers -----------------------------------------------------------------------------------


@numba.njit(**jit_options)
def f32(v: float) -> float:
    """What MAVLink's float32 does to a value (link/wire.py does it with struct in the scalar engine)."""
    return np.float64(np.float32(v))


@numba.njit(**jit_options)
def v3(a, j):
    return (a[j], a[j + 1], a[j + 2])


@numba.njit(**jit_options)
def m4(a, j):
    return (
        (a[j], a[j + 1], a[j + 2], a[j + 3]),
        (a[j + 4], a[j + 5], a[j + 6], a[j + 7]),
        (a[j + 8], a[j + 9], a[j + 10], a[j + 11]),
        (a[j + 12], a[j + 13], a[j + 14], a[j + 15]),
    )


@numba.njit(**jit_options)
def finite13(x) -> bool:
    for j in range(13):
        if not math.isfinite(x[j]):
            return False
    return True


@numba.njit(**jit_options)
def put3(a, j, v):
    a[j], a[j + 1], a[j + 2] = v[0], v[1], v[2]


# --- the kernel --------------------------------------------------------------------------------------


@numba.njit(**jit_options)
def fly_chunk(C, I, step0, steps, dt_us, substeps, pdt_us, pdt, VS, VI, QT, QSQ, CS, CI, noise, nz_at, out):
    """Fly control steps step0 .. step0 + steps - 1 of every vehicle not yet diverged.

    C, I: per-vehicle constants (fleet/constants.py); VS, VI, QT, QSQ, CS, CI: state (updated);
    noise: one (N, n, 3) buffer per stream drawn here, nz_at their read positions (updated);
    out[k, i, :]: the record row of vehicle i at step step0 + k (fleet.kernel.RECORD_COLUMNS)."""
    n_vehicles = C.shape[0]
    w = np.zeros(MAX_SCRATCH)  # the estimator's scratch
    dist_nz, gyro_nz, walk_nz, att_nz = noise
    for i in range(n_vehicles):
        if VI[i, VI_DIVERGED] >= 0:
            continue
        c, ic, vs, cs = C[i], I[i], VS[i], CS[i]
        ekind, est_c, est_s = ic[I_ESTIMATOR], c[C_EST : C_EST + EST_STATE], cs[CS_EST : CS_EST + EST_STATE]
        jx, jy, jz = c[C_INERTIA], c[C_INERTIA + 1], c[C_INERTIA + 2]  # the plant's (its truth)
        inertia = v3(c, C_CTL_INERTIA)  # what the controller believes
        mass, drag, grav = c[C_MASS], c[C_DRAG], c[C_GRAVITY]
        forward, inverse = m4(c, C_FORWARD), m4(c, C_INVERSE)  # the controller's mixer
        sq_lo, sq_hi = c[C_SQ_MIN], c[C_SQ_MAX]
        plant_forward = m4(c, C_PLANT_FORWARD)  # the rotors' physics
        p_lo, p_hi = c[C_PLANT_SQ_MIN], c[C_PLANT_SQ_MAX]
        kind, gain_at = ic[I_CONTROLLER], ic[I_GAIN_AT]
        rl_c, rl_s = c[C_RL : C_RL + MAX_CONSTANTS], cs[CS_RL : CS_RL + MAX_STATE]
        dist_kind = ic[I_DISTURBANCE]
        x = (vs[0], vs[1], vs[2], vs[3], vs[4], vs[5], vs[6], vs[7], vs[8], vs[9], vs[10], vs[11], vs[12])
        wrench = (vs[VS_WRENCH], vs[VS_WRENCH + 1], vs[VS_WRENCH + 2], vs[VS_WRENCH + 3])
        target = (vs[VS_TARGET], vs[VS_TARGET + 1], vs[VS_TARGET + 2], vs[VS_TARGET + 3])
        speeds = (vs[VS_SPEEDS], vs[VS_SPEEDS + 1], vs[VS_SPEEDS + 2], vs[VS_SPEEDS + 3])
        dist, drift = v3(vs, VS_DIST), v3(vs, VS_DRIFT)
        q_head, q_len = VI[i, VI_Q_HEAD], VI[i, VI_Q_LEN]
        q_cap = QT.shape[1]
        at_d, at_g, at_w, at_a = nz_at[i, NZ_DIST], nz_at[i, NZ_GYRO], nz_at[i, NZ_WALK], nz_at[i, NZ_ATT]
        has_walk = c[C_WALK_STEP] != 0.0 or c[C_WALK_STEP + 1] != 0.0 or c[C_WALK_STEP + 2] != 0.0
        for k in range(steps):
            t_us = (step0 + k) * dt_us
            # --- the vehicle senses (VehicleModel.sense)
            quat = (x[6], x[7], x[8], x[9])
            euler_true = quat_to_euler(quat)
            rates_true = (x[10], x[11], x[12])
            gyro = gyro_reading(rates_true, v3(c, C_GYRO_BIAS), drift, v3(c, C_GYRO_SIGMA), v3(gyro_nz[i, at_g], 0))
            if has_walk:
                drift = noisy3(drift, v3(c, C_WALK_STEP), v3(walk_nz[i, at_w], 0))
                at_w += 1
            at_g += 1
            has_att = t_us >= VI[i, VI_ATT_NEXT]
            att = (0.0, 0.0, 0.0)
            if has_att:
                while VI[i, VI_ATT_NEXT] <= t_us:
                    VI[i, VI_ATT_NEXT] += ic[I_ATT_PERIOD_US]
                att = attitude_reading(euler_true, v3(c, C_ATT_SIGMA), v3(att_nz[i, at_a], 0))
                at_a += 1
            bias_true = add3(v3(c, C_GYRO_BIAS), drift)
            # --- across the wire (link/wire.py)
            gyro = (f32(gyro[0]), f32(gyro[1]), f32(gyro[2]))
            if has_att:
                att = (f32(att[0]), f32(att[1]), f32(att[2]))
            # --- the controller's step (FlightController.step)
            last_us = CI[i, CI_LAST_US]
            dt = c[C_NOMINAL_DT] if last_us < 0 else (t_us - last_us) * 1e-6
            dt = min(dt, MAX_GAP_S)
            CI[i, CI_LAST_US] = t_us
            if last_us >= 0:
                est_predict(ekind, est_c, est_s, w, gyro, dt)
                put3(cs, CS_GYRO, gyro_integration(v3(cs, CS_GYRO), gyro, dt))
            if has_att:
                est_update(ekind, est_c, est_s, w, att)
                if CI[i, CI_GYRO_INIT] == 0:
                    put3(cs, CS_GYRO, att)
                    CI[i, CI_GYRO_INIT] = 1
            euler_ekf, bias = est_output(ekind, est_c, est_s)
            rate_meas = (gyro[0] - bias[0], gyro[1] - bias[1], gyro[2] - bias[2])
            if ic[I_USE_TRUTH] == 1:
                euler = quat_to_euler((f32(quat[0]), f32(quat[1]), f32(quat[2]), f32(quat[3])))
            else:
                euler = euler_ekf
            t_s = t_us * 1e-6
            ax0 = harmonic_axis(
                t_s,
                (
                    (c[C_REF], c[C_REF + 1], c[C_REF + 2]),
                    (c[C_REF + 3], c[C_REF + 4], c[C_REF + 5]),
                    (c[C_REF + 6], c[C_REF + 7], c[C_REF + 8]),
                ),
            )
            ax1 = harmonic_axis(
                t_s,
                (
                    (c[C_REF + 9], c[C_REF + 10], c[C_REF + 11]),
                    (c[C_REF + 12], c[C_REF + 13], c[C_REF + 14]),
                    (c[C_REF + 15], c[C_REF + 16], c[C_REF + 17]),
                ),
            )
            ax2 = harmonic_axis(
                t_s,
                (
                    (c[C_REF + 18], c[C_REF + 19], c[C_REF + 20]),
                    (c[C_REF + 21], c[C_REF + 22], c[C_REF + 23]),
                    (c[C_REF + 24], c[C_REF + 25], c[C_REF + 26]),
                ),
            )
            eta_d = (ax0[0], ax1[0], ax2[0])
            eta_dot_d = (ax0[1], ax1[1], ax2[1])
            eta_ddot_d = (ax0[2], ax1[2], ax2[2])
            feedforward = ic[I_FEEDFORWARD] == 1
            rate_sp, _ = attitude_pd(
                euler, rate_meas, eta_d, eta_dot_d, v3(c, C_KP), v3(c, C_KD), feedforward, c[C_RATE_LIMIT]
            )
            if ic[I_NUMERIC_RATE_SP_DOT] == 0 or CI[i, CI_LAST_SP] == 0 or dt <= 0.0:
                rate_sp_dot = body_rates_dot(eta_d, eta_dot_d, eta_ddot_d) if feedforward else (0.0, 0.0, 0.0)
            else:
                rate_sp_dot = rate_sp_difference(rate_sp, v3(cs, CS_LAST_SP), dt)
            put3(cs, CS_LAST_SP, rate_sp)
            CI[i, CI_LAST_SP] = 1
            # the rate loop (its spec's step), with the allocator's saturation of the last step
            torque, sliding, saturated = rate_step(
                kind, rl_c, rl_s, rate_meas, rate_sp, rate_sp_dot, inertia, v3(c, C_LIMIT), dt, v3(cs, CS_SAT)
            )
            thrust = tilt_compensated_thrust(c[C_HOVER_N], euler[0], euler[1])
            wanted = (thrust, torque[0], torque[1], torque[2])
            sq = allocate(inverse, wanted, sq_lo, sq_hi)
            applied_est = apply4(forward, sq)
            for j in range(3):
                cs[CS_SAT + j] = saturation_direction(wanted[j + 1], applied_est[j + 1])
            # the command across the wire, then the vehicle's checks (samples.controls_valid)
            ctl = (f32(sq[0] / sq_hi), f32(sq[1] / sq_hi), f32(sq[2] / sq_hi), f32(sq[3] / sq_hi))
            valid = True
            for j in range(4):
                if not (ctl[j] == ctl[j] and 0.0 <= ctl[j] <= 1.0):
                    valid = False
            if valid:  # the vehicle's Mixer.from_fractions, then Rotors.command: clipped, queued behind the delay
                cmd_sq = (ctl[0] * p_hi, ctl[1] * p_hi, ctl[2] * p_hi, ctl[3] * p_hi)
                cmd_sq = (
                    p_lo if cmd_sq[0] < p_lo else p_hi if cmd_sq[0] > p_hi else cmd_sq[0],
                    p_lo if cmd_sq[1] < p_lo else p_hi if cmd_sq[1] > p_hi else cmd_sq[1],
                    p_lo if cmd_sq[2] < p_lo else p_hi if cmd_sq[2] > p_hi else cmd_sq[2],
                    p_lo if cmd_sq[3] < p_lo else p_hi if cmd_sq[3] > p_hi else cmd_sq[3],
                )
                slot = (q_head + q_len) % q_cap
                QT[i, slot] = t_us + ic[I_DELAY_US]
                for j in range(4):
                    QSQ[i, slot, j] = cmd_sq[j]
                q_len += 1
            # --- physics over the control period (VehicleModel.advance)
            if dist_kind == 1:
                dist = scaled3(v3(c, C_DIST_SIGMA), v3(dist_nz[i, at_d], 0))
                at_d += 1
            s1 = s2 = s3 = s4 = 0.0
            t_sub = t_us
            for _ in range(substeps):
                while q_len > 0 and QT[i, q_head] <= t_sub:
                    target = (QSQ[i, q_head, 0], QSQ[i, q_head, 1], QSQ[i, q_head, 2], QSQ[i, q_head, 3])
                    q_head = (q_head + 1) % q_cap
                    q_len -= 1
                if ic[I_MOTOR_LAG] == 1:
                    speeds = motor_lag(speeds, target, pdt, c[C_MOTOR_TAU])
                    sq_now = squares4(speeds)
                    sq_now = (
                        p_lo if sq_now[0] < p_lo else p_hi if sq_now[0] > p_hi else sq_now[0],
                        p_lo if sq_now[1] < p_lo else p_hi if sq_now[1] > p_hi else sq_now[1],
                        p_lo if sq_now[2] < p_lo else p_hi if sq_now[2] > p_hi else sq_now[2],
                        p_lo if sq_now[3] < p_lo else p_hi if sq_now[3] > p_hi else sq_now[3],
                    )
                else:
                    sq_now = target
                u1, u2, u3, u4 = apply4(plant_forward, sq_now)
                d = dist
                if dist_kind == 0:
                    dist = gauss_markov_step(dist, c[C_GM_A], c[C_GM_B], v3(c, C_DIST_SIGMA), v3(dist_nz[i, at_d], 0))
                    at_d += 1
                x = rk4_step(x, pdt, u1, u2 + d[0], u3 + d[1], u4 + d[2], jx, jy, jz, mass, drag, grav)
                s1 += u1
                s2 += u2
                s3 += u3
                s4 += u4
                t_sub += pdt_us
            n = float(substeps)
            wrench = (s1 / n, s2 / n, s3 / n, s4 / n)
            # --- the record row (sim.py: the truth sensed, the wrench just applied, the controller's status)
            row = out[k, i]
            row[O_T] = t_s
            put3(row, O_ETA_TRUE, euler_true)
            put3(row, O_BIAS_TRUE, bias_true)
            put3(row, O_RATE_TRUE, rates_true)
            put3(row, O_TORQUE_APPLIED, (wrench[1], wrench[2], wrench[3]))
            row[O_THRUST_APPLIED] = wrench[0]
            put3(row, O_ETA_D, eta_d)
            put3(row, O_ETA_FB, euler)
            put3(row, O_ETA_EKF, euler_ekf)
            put3(row, O_ETA_GYRO, v3(cs, CS_GYRO))
            put3(row, O_BIAS_EKF, bias)
            put3(row, O_RATE_D, rate_sp)
            put3(row, O_RATE_MEAS, gyro)
            put3(row, O_TORQUE_CMD, torque)
            put3(row, O_SLIDING, sliding)
            put3(row, O_GAIN, (0.0, 0.0, 0.0) if gain_at < 0 else v3(rl_s, gain_at))
            put3(
                row,
                O_SATURATED,
                (1.0 if saturated[0] else 0.0, 1.0 if saturated[1] else 0.0, 1.0 if saturated[2] else 0.0),
            )
            if not finite13(x) or lost(
                rates_true, (euler_ekf[0], euler_ekf[1], euler_ekf[2], bias[0], bias[1], bias[2]), torque
            ):
                VI[i, VI_DIVERGED] = step0 + k
                break
        for j in range(13):
            vs[j] = x[j]
        for j in range(4):
            vs[VS_WRENCH + j] = wrench[j]
            vs[VS_TARGET + j] = target[j]
            vs[VS_SPEEDS + j] = speeds[j]
        put3(vs, VS_DIST, dist)
        put3(vs, VS_DRIFT, drift)
        VI[i, VI_Q_HEAD], VI[i, VI_Q_LEN] = q_head, q_len
        nz_at[i, NZ_DIST], nz_at[i, NZ_GYRO], nz_at[i, NZ_WALK], nz_at[i, NZ_ATT] = at_d, at_g, at_w, at_a
