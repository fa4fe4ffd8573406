"""What each fleet vehicle is made of, as rows of numbers for the kernel.

Every value is read off the scalar engine's own objects (VehicleModel, FlightController, their mixer,
rotors, sensors, EKF and loops) built from the flight's Params, so a vehicle's constants are derived
by exactly the code `sim --engine scalar` runs: one derivation, not two. Flights that differ only in
their seed share one row (the noise is the seed's, not the params').

A row is floats (C_*) and integers (I_*); the names below are the kernel's column indices.
"""

from __future__ import annotations

import numpy as np

from sitl_iasmc.control.pipeline import FlightController
from sitl_iasmc.control.spec import MAX_CONSTANTS, MAX_STATE
from sitl_iasmc.estimation import registry as estimators
from sitl_iasmc.estimation.spec import MAX_CONSTANTS as EST_CONSTANTS
from sitl_iasmc.estimation.spec import MAX_STATE as EST_STATE
from sitl_iasmc.params import Params
from vehicle.model import VehicleModel

DISTURBANCE_KINDS = {"gauss-markov": 0, "white": 1, "none": 2}


class _Columns:
    """Consecutive named column blocks; `take(name, width)` returns the block's first index."""

    def __init__(self) -> None:
        self.width = 0
        self.names: dict[str, tuple[int, int]] = {}

    def take(self, name: str, width: int = 1) -> int:
        start = self.width
        self.names[name] = (start, width)
        self.width += width
        return start


_c, _i = _Columns(), _Columns()
# airframe and plant
C_MASS, C_GRAVITY, C_DRAG, C_INERTIA = _c.take("mass"), _c.take("gravity"), _c.take("drag"), _c.take("inertia", 3)
C_FORWARD, C_INVERSE = _c.take("forward", 16), _c.take("inverse", 16)
C_SQ_MIN, C_SQ_MAX, C_HOVER_N = _c.take("sq_min"), _c.take("sq_max"), _c.take("hover_thrust")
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
# controller: reference, EKF, outer loop, rate loop
C_NOMINAL_DT = _c.take("nominal_dt")
C_REF = _c.take("reference", 27)  # axis-major: 3 harmonics x (amplitude rad, frequency, phase)
# the estimator's own (sitl_iasmc/estimation/spec.py): its constants, and its state at the start
C_EST, C_EST0 = _c.take("estimator_constants", EST_CONSTANTS), _c.take("estimator_state0", EST_STATE)
C_KP, C_KD, C_RATE_LIMIT = _c.take("kp", 3), _c.take("kd", 3), _c.take("rate_limit")
C_LIMIT = _c.take("torque_limit", 3)
# the rate loop's own (sitl_iasmc/control/spec.py): its constants, and its state at the start
C_RL, C_RL0 = _c.take("rate_loop_constants", MAX_CONSTANTS), _c.take("rate_loop_state0", MAX_STATE)
# what the controller believes where the vehicle may differ ([truth], [uncertainty]): the inertia of its
# rate loop, its mixer and rotor limits; C_INERTIA, C_PLANT_FORWARD and C_PLANT_SQ_* are the plant's
C_CTL_INERTIA = _c.take("controller_inertia", 3)
C_PLANT_FORWARD = _c.take("plant_forward", 16)
C_PLANT_SQ_MIN, C_PLANT_SQ_MAX = _c.take("plant_sq_min"), _c.take("plant_sq_max")
N_FLOATS = _c.width

# I_CONTROLLER: the rate loop's index in the kernel's dispatch (fleet/compose.py); I_GAIN_AT: where its
# state holds the telemetry's gain (-1: none)
I_CONTROLLER, I_GAIN_AT, I_FEEDFORWARD, I_NUMERIC_RATE_SP_DOT = (
    _i.take(n) for n in ("controller", "gain_at", "feedforward", "numeric_rate_sp_dot")
)
I_USE_TRUTH, I_DISTURBANCE, I_DELAY_US, I_ATT_PERIOD_US = (
    _i.take(n) for n in ("use_truth", "disturbance", "delay_us", "att_period_us")
)
I_MOTOR_LAG, I_ESTIMATOR = _i.take("motor_lag"), _i.take("estimator")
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
    ctl_kinds, est_kinds = kinds or ((controller,), (params.scenario.estimator,))
    v = VehicleModel(params, seed)
    fc = FlightController(params, controller)
    c, i = np.zeros(N_FLOATS), np.zeros(N_INTS, dtype=np.int64)
    plant, mixer = v.plant, fc.mixer
    c[C_MASS], c[C_GRAVITY], c[C_DRAG] = plant.mass_kg, plant.gravity, plant.drag
    c[C_INERTIA : C_INERTIA + 3] = plant.inertia
    c[C_PLANT_FORWARD : C_PLANT_FORWARD + 16] = np.array(v.mixer.forward).ravel()
    c[C_PLANT_SQ_MIN], c[C_PLANT_SQ_MAX] = v.mixer.speed_sq_min, v.mixer.speed_sq_max
    c[C_FORWARD : C_FORWARD + 16] = np.array(mixer.forward).ravel()
    c[C_INVERSE : C_INVERSE + 16] = np.array(mixer.inverse).ravel()
    c[C_SQ_MIN], c[C_SQ_MAX] = mixer.speed_sq_min, mixer.speed_sq_max
    c[C_CTL_INERTIA : C_CTL_INERTIA + 3] = fc.rate_loop.inertia
    af = params.airframe
    c[C_HOVER_N] = af.mass_kg * af.gravity_m_s2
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
    c[C_NOMINAL_DT] = fc.nominal_dt
    c[C_REF : C_REF + 27] = np.array(fc.reference.axes).ravel()
    est = estimators.get(params.scenario.estimator)
    est_c, est_s = list(est.constants(params)), list(est.initial(params))
    if len(est_c) > EST_CONSTANTS:
        raise ValueError(f"estimator {est.name} has {len(est_c)} constants; the fleet takes {EST_CONSTANTS}")
    c[C_EST : C_EST + len(est_c)] = est_c
    c[C_EST0 : C_EST0 + len(est_s)] = est_s
    i[I_ESTIMATOR] = est_kinds.index(est.name)
    outer = fc.outer
    c[C_KP : C_KP + 3], c[C_KD : C_KD + 3], c[C_RATE_LIMIT] = outer.kp, outer.kd, outer.rate_limit
    loop = fc.rate_loop
    c[C_LIMIT : C_LIMIT + 3] = loop.limit
    spec = loop.spec
    if len(loop.constants) > MAX_CONSTANTS:
        raise ValueError(f"controller {spec.name} has {len(loop.constants)} constants; the fleet takes {MAX_CONSTANTS}")
    c[C_RL : C_RL + len(loop.constants)] = loop.constants
    c[C_RL0 : C_RL0 + len(loop.state)] = loop.state
    i[I_CONTROLLER] = ctl_kinds.index(spec.name)
    i[I_GAIN_AT] = spec.state_blocks[spec.gain_block][0] if spec.gain_block else -1
    i[I_FEEDFORWARD] = int(outer.feedforward)
    i[I_NUMERIC_RATE_SP_DOT] = int(outer.rate_sp_dot_mode == "numeric")
    i[I_USE_TRUTH] = int(fc.use_truth)
    i[I_DISTURBANCE] = DISTURBANCE_KINDS[d.model]
    i[I_DELAY_US] = v.rotors.delay_us
    i[I_ATT_PERIOD_US] = v.attitude_sensor.period_us
    i[I_MOTOR_LAG] = int(v.rotors.time_constant_s > 0.0)
    return c, i
