"""The fleet kernel: K control steps of N vehicle + controller pairs, compiled by numba.

Each step of each vehicle makes the calls of the scalar loop (`sitl_iasmc.sim.simulate`) in its order:
sense (truth, `gyro_sample`, the attitude measurement when `next_due` says), float32 wire rounding, the
controller's step, float32 rounding of the command and the vehicle's check (`fractions_valid`),
actuation behind the transport delay, and the physics substeps (`rotor_speeds`, `physics_substep`).
Those are the laws (sitl_iasmc/laws.py), compiled from the same source the scalar engine runs; what is
the kernel's own is the containers: rows, a ring buffer of commands, noise drawn in blocks.

The controller's step is control/loop.py's `control_step`, the one FlightController runs; its calls
into the rate loop and the estimator are their specs' own functions (sitl_iasmc/control/spec.py,
sitl_iasmc/estimation/spec.py), reached through fleet/dispatch.py. The EKF's are filterpy's arithmetic
through the same BLAS and LAPACK routines (estimation/ekf_spec.py), so they give filterpy's bits.
The accelerometer and magnetometer are not simulated: nothing downstream reads them, and their noise
streams are their own, so leaving them out changes no other number.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from sitl_iasmc import layout
from sitl_iasmc.allocation import clip4
from sitl_iasmc.control import loop
from sitl_iasmc.control.loop import m4, put3, v3
from sitl_iasmc.control.spec import MAX_CONSTANTS, MAX_STATE
from sitl_iasmc.divergence import lost
from sitl_iasmc.estimation.spec import MAX_SCRATCH
from sitl_iasmc.estimation.spec import MAX_STATE as EST_STATE
from sitl_iasmc.fleet import (
    dispatch,
    jit,  # noqa: F401 - registers the laws and the cache before anything compiles
)
from sitl_iasmc.fleet.constants import (
    C_ATT_SIGMA,
    C_DIST_SIGMA,
    C_DRAG,
    C_EST,
    C_GM_A,
    C_GM_B,
    C_GRAVITY,
    C_GYRO_BIAS,
    C_GYRO_SIGMA,
    C_HOVER_N,
    C_INERTIA,
    C_MASS,
    C_MOTOR_TAU,
    C_PLANT_FORWARD,
    C_PLANT_SQ_MAX,
    C_PLANT_SQ_MIN,
    C_RL,
    C_SQ_MAX,
    C_WALK_STEP,
    I_ATT_PERIOD_US,
    I_CONTROLLER,
    I_DELAY_US,
    I_DISTURBANCE,
    I_ESTIMATOR,
    I_GAIN_AT,
    I_USE_TRUTH,
)
from sitl_iasmc.frames import quat_to_euler
from sitl_iasmc.samples import fractions_valid
from vehicle.disturbance import ZERO3, scaled3
from vehicle.model import physics_substep
from vehicle.rotors import rotor_speeds
from vehicle.sensors import add3, attitude_reading, gyro_sample, next_due

jit_options = {"cache": True, "nogil": True, "error_model": "numpy"}

# The rate loops this kernel flies, in the order of their I_CONTROLLER index, and the one function that
# steps any of them (fleet/dispatch.py): the kernel of the built-in controllers unless fleet/compose.py
# is building one for another set.
KINDS = dispatch.composing()
control_step = loop.compiled(dispatch.rate_step(KINDS), *dispatch.estimator_steps(KINDS))

# --- state layouts -----------------------------------------------------------------------------------
# vehicle floats: plant state, applied wrench, rotor target and speeds, disturbance, gyro drift
VS_X, VS_WRENCH, VS_TARGET, VS_SPEEDS, VS_DIST, VS_DRIFT, N_VS = 0, 13, 17, 21, 25, 28, 31
# vehicle ints: next attitude sample (us), rotor queue head and length, diverged at step (-1: never)
VI_ATT_NEXT, VI_Q_HEAD, VI_Q_LEN, VI_DIVERGED, N_VI = 0, 1, 2, 3, 4
# controller floats: the step's own (control/loop.py: gyro-only attitude, saturation, last w_d), the rate
# loop's state, the estimator's; controller ints: the step's own
CS_GYRO, CS_RL = loop.CS_GYRO, loop.N_CS
CS_EST = CS_RL + MAX_STATE
N_CS = CS_EST + EST_STATE
N_CI = loop.N_CI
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
def finite13(x) -> bool:
    for j in range(13):
        if not math.isfinite(x[j]):
            return False
    return True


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
        mass, drag, grav = c[C_MASS], c[C_DRAG], c[C_GRAVITY]
        sq_hi = c[C_SQ_MAX]  # the controller's mixer's (its `motors` output is w^2 / w_max^2)
        plant_forward = m4(c, C_PLANT_FORWARD)  # the rotors' physics
        p_lo, p_hi = c[C_PLANT_SQ_MIN], c[C_PLANT_SQ_MAX]
        kind, gain_at, use_truth = ic[I_CONTROLLER], ic[I_GAIN_AT], ic[I_USE_TRUTH] == 1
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
            walk = v3(walk_nz[i, at_w], 0) if has_walk else ZERO3  # (a zero walk is not drawn: 0 * n adds 0)
            at_w += 1 if has_walk else 0
            gyro, drift = gyro_sample(
                rates_true, v3(c, C_GYRO_BIAS), drift, v3(c, C_GYRO_SIGMA), v3(c, C_WALK_STEP), v3(gyro_nz[i, at_g], 0),
                walk,
            )  # fmt: skip
            at_g += 1
            bias_true = add3(v3(c, C_GYRO_BIAS), drift)  # what sim.py records: gyro.total_bias after the sample
            has_att = t_us >= VI[i, VI_ATT_NEXT]
            att = ZERO3
            if has_att:
                VI[i, VI_ATT_NEXT] = next_due(VI[i, VI_ATT_NEXT], t_us, ic[I_ATT_PERIOD_US])
                att = attitude_reading(euler_true, v3(c, C_ATT_SIGMA), v3(att_nz[i, at_a], 0))
                at_a += 1
            # --- across the wire (link/wire.py)
            gyro = (f32(gyro[0]), f32(gyro[1]), f32(gyro[2]))
            if has_att:
                att = (f32(att[0]), f32(att[1]), f32(att[2]))
            # --- the controller's step (control/loop.py, as FlightController.step runs it)
            truth = quat_to_euler((f32(quat[0]), f32(quat[1]), f32(quat[2]), f32(quat[3]))) if use_truth else att
            (euler, euler_ekf, bias, _, eta_d, _, _, rate_sp, _, torque, sliding, saturated, _, sq) = control_step(
                c, ic, cs, CI[i], kind, rl_c, rl_s, ekind, est_c, est_s, w, t_us, gyro, has_att, att, use_truth,
                truth, c[C_HOVER_N],
            )  # fmt: skip
            t_s = t_us * 1e-6
            # the command across the wire, then the vehicle's checks (samples.controls_valid)
            ctl = (f32(sq[0] / sq_hi), f32(sq[1] / sq_hi), f32(sq[2] / sq_hi), f32(sq[3] / sq_hi))
            if fractions_valid(
                ctl
            ):  # the vehicle's Mixer.from_fractions, then Rotors.command: clipped, queued behind the delay
                cmd_sq = clip4((ctl[0] * p_hi, ctl[1] * p_hi, ctl[2] * p_hi, ctl[3] * p_hi), p_lo, p_hi)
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
                speeds, sq_now = rotor_speeds(speeds, target, pdt, c[C_MOTOR_TAU], p_lo, p_hi)
                noise_gm = ZERO3
                if dist_kind == 0:
                    noise_gm = v3(dist_nz[i, at_d], 0)
                    at_d += 1
                x, dist, u = physics_substep(
                    x, sq_now, dist, noise_gm, dist_kind == 0, c[C_GM_A], c[C_GM_B], v3(c, C_DIST_SIGMA), plant_forward,
                    pdt, jx, jy, jz, mass, drag, grav,
                )  # fmt: skip
                s1 += u[0]
                s2 += u[1]
                s3 += u[2]
                s4 += u[3]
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
