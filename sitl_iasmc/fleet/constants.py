"""What each fleet vehicle is made of, as rows of numbers for the kernel.

Every value is read off the scalar engine's own objects (VehicleModel, FlightController, their mixer,
rotors, sensors, EKF and loops) built from the flight's Params, so a vehicle's constants are derived
by exactly the code `sim --engine scalar` runs: one derivation, not two. Flights that differ only in
their seed share one row (the noise is the seed's, not the params').

A row is floats (C_*) and integers (I_*); the names below are the kernel's column indices.
"""

from __future__ import annotations

import numpy as np

from sitl_iasmc.control.loop import (  # noqa: F401 - the kernel reads the controller's columns from here
    C_CTL_INERTIA,
    C_EST,
    C_EST0,
    C_FORWARD,
    C_HOVER_N,
    C_INVERSE,
    C_KD,
    C_KP,
    C_LIMIT,
    C_NOMINAL_DT,
    C_RATE_LIMIT,
    C_REF,
    C_RL,
    C_RL0,
    C_SQ_MAX,
    C_SQ_MIN,
    I_CONTROLLER,
    I_ESTIMATOR,
    I_FEEDFORWARD,
    I_GAIN_AT,
    I_NUMERIC_RATE_SP_DOT,
    I_USE_TRUTH,
    Columns,
    controller_row,
)
from sitl_iasmc.control.loop import N_FLOATS as N_CTL_FLOATS
from sitl_iasmc.control.loop import N_INTS as N_CTL_INTS
from sitl_iasmc.control.pipeline import FlightController
from sitl_iasmc.params import Params
from vehicle.model import VehicleModel

DISTURBANCE_KINDS = {"gauss-markov": 0, "white": 1, "none": 2}


# the controller's columns come first (control/loop.py: what control_step reads); the vehicle's follow
_c, _i = Columns(start=N_CTL_FLOATS), Columns(start=N_CTL_INTS)
# airframe and plant
C_MASS, C_GRAVITY, C_DRAG, C_INERTIA = _c.take("mass"), _c.take("gravity"), _c.take("drag"), _c.take("inertia", 3)
C_MOTOR_TAU = _c.take("motor_time_constant")
C_X0, C_WRENCH0, C_TARGET0, C_SPEEDS0 = (
    _c.take("x0", 13),
    _c.take("wrench0", 4),
    _c.take("target0", 4),
    _c.take("speeds0", 4),
)
# disturbance and sensors
C_GM_A, C_GM_B, C_DIST_SIGMA = _c.take("gm_a"), _c.take("gm_b"), _c.take("dist_sigma", 3)
C_GYRO_SIGMA, C_GYRO_BIAS, C_WALK_STEP = _c.take("gyro_sigma", 3), _c.take("gyro_bias", 3), _c.take("walk_step", 3)
C_ATT_SIGMA = _c.take("att_sigma", 3)
# the rotors' physics (with [truth] and [uncertainty], they may differ from the controller's mixer)
C_PLANT_FORWARD = _c.take("plant_forward", 16)
C_PLANT_SQ_MIN, C_PLANT_SQ_MAX = _c.take("plant_sq_min"), _c.take("plant_sq_max")
N_FLOATS = _c.width

I_DISTURBANCE, I_DELAY_US, I_ATT_PERIOD_US = (_i.take(n) for n in ("disturbance", "delay_us", "att_period_us"))
N_INTS = _i.width


def time_grid(params: Params) -> tuple[int, int, int, float, float]:
    """What every vehicle of one fleet shares: (control period us, physics substeps, control steps,
    physics dt s, control dt s). Flights that differ here fly in separate fleets."""
    sc = params.scenario
    dt_us = int(round(sc.control_dt_s * 1e6))
    substeps = int(round(sc.control_dt_s / sc.physics_dt_s))
    steps = int(round(sc.duration_s / sc.control_dt_s))
    return dt_us, substeps, steps, sc.physics_dt_s, sc.control_dt_s


def constants_row(
    params: Params, controller: str, seed: int = 0, kinds: tuple[tuple[str, ...], tuple[str, ...]] | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """(floats, ints) of one vehicle + controller pair, read off the scalar engine's objects. The seed
    matters only where the vehicle is drawn per flight ([uncertainty]); the fleet draws its own noise.
    `kinds`: the controllers and estimators of the kernel that flies it, in its dispatch order
    (fleet/compose.py)."""
    v = VehicleModel(params, seed)
    fc = FlightController(params, controller)
    c, i = np.zeros(N_FLOATS), np.zeros(N_INTS, dtype=np.int64)
    c[:N_CTL_FLOATS], i[:N_CTL_INTS] = controller_row(fc, kinds)
    plant = v.plant
    c[C_MASS], c[C_GRAVITY], c[C_DRAG] = plant.mass_kg, plant.gravity, plant.drag
    c[C_INERTIA : C_INERTIA + 3] = plant.inertia
    c[C_PLANT_FORWARD : C_PLANT_FORWARD + 16] = np.array(v.mixer.forward).ravel()
    c[C_PLANT_SQ_MIN], c[C_PLANT_SQ_MAX] = v.mixer.speed_sq_min, v.mixer.speed_sq_max
    c[C_MOTOR_TAU] = v.rotors.time_constant_s
    c[C_X0 : C_X0 + 13] = v.state
    c[C_WRENCH0 : C_WRENCH0 + 4] = v.applied_wrench
    c[C_TARGET0 : C_TARGET0 + 4] = v.rotors._target_sq
    c[C_SPEEDS0 : C_SPEEDS0 + 4] = v.rotors._speeds
    d = v.disturbance
    c[C_GM_A], c[C_GM_B] = d._a, d._b
    c[C_DIST_SIGMA : C_DIST_SIGMA + 3] = d.sigma
    c[C_GYRO_SIGMA : C_GYRO_SIGMA + 3] = v.gyro.sigma
    c[C_GYRO_BIAS : C_GYRO_BIAS + 3] = v.gyro.bias
    c[C_WALK_STEP : C_WALK_STEP + 3] = v.gyro.walk_step
    c[C_ATT_SIGMA : C_ATT_SIGMA + 3] = v.attitude_sensor.sigma
    i[I_DISTURBANCE] = DISTURBANCE_KINDS[d.model]
    i[I_DELAY_US] = v.rotors.delay_us
    i[I_ATT_PERIOD_US] = v.attitude_sensor.period_us
    return c, i
