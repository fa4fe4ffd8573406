import math

import numpy as np

from sitl_iasmc.frames import euler_to_quat
from sitl_iasmc.params import AirframeParams, load_params
from vehicle.model import VehicleModel
from vehicle.plant import RigidBodyPlant


def _state(euler=(0.3, -0.2, 1.0), rates=(0.8, -1.1, 1.5)):
    return (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, *euler_to_quat(*euler), *rates)


def test_torque_free_rotation_conserves_energy_and_inertial_momentum():
    plant = RigidBodyPlant(AirframeParams(inertia_kg_m2=(0.008, 0.011, 0.014)))  # three distinct axes
    x = _state()
    e0, h0 = plant.rotational_energy(x), np.array(plant.angular_momentum_world(x))
    for _ in range(10_000):  # 10 s at 1 ms
        x = plant.step(x, 0.001, 0.0, 0.0, 0.0, 0.0)
    assert abs(plant.rotational_energy(x) - e0) / e0 < 1e-9
    assert np.linalg.norm(np.array(plant.angular_momentum_world(x)) - h0) / np.linalg.norm(h0) < 1e-9
    # and the rotation really happened (not a frozen state)
    assert abs(x[10] - 0.8) > 1e-3


def test_unrolled_step_equals_textbook_rk4():
    plant = RigidBodyPlant(AirframeParams(linear_drag_n_s_m=0.3))
    x = (1.0, 2.0, -3.0, 0.4, -0.2, 0.1, *euler_to_quat(0.2, 0.1, -0.5), 0.3, -0.4, 0.5)
    u = (9.0, 0.01, -0.02, 0.003)
    dt = 0.001
    f = plant.derivative
    k1 = np.array(f(x, *u))
    k2 = np.array(f(tuple(np.array(x) + dt / 2 * k1), *u))
    k3 = np.array(f(tuple(np.array(x) + dt / 2 * k2), *u))
    k4 = np.array(f(tuple(np.array(x) + dt * k3), *u))
    y = np.array(x) + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    y[6:10] /= np.linalg.norm(y[6:10])
    np.testing.assert_allclose(plant.step(x, dt, *u), y, rtol=0, atol=1e-15)


def test_hover_thrust_holds_position():
    p = load_params("paper-attitude", overrides=["disturbance.model=none", "actuator.delay_s=0"])
    v = VehicleModel(p)
    p0 = v.truth().position_ned_m
    hover = v.mixer.to_fractions(v.mixer.speeds_sq((p.airframe.mass_kg * p.airframe.gravity_m_s2, 0, 0, 0)))
    from sitl_iasmc.samples import ActuatorCommand

    for _ in range(2000):  # 10 s
        assert v.actuate(ActuatorCommand(v.time_usec, hover))
        v.advance()
    truth = v.truth()
    assert np.linalg.norm(np.subtract(truth.position_ned_m, p0)) < 1e-9
    assert max(abs(a) for a in truth.euler_rad) < 1e-12


def test_free_fall_without_thrust_follows_gravity():
    plant = RigidBodyPlant(AirframeParams())
    x = _state(rates=(0.0, 0.0, 0.0))
    for _ in range(1000):
        x = plant.step(x, 0.001, 0.0, 0.0, 0.0, 0.0)
    assert math.isclose(x[2], 0.5 * 9.81 * 1.0**2, rel_tol=1e-12)  # NED: down is positive
    assert math.isclose(x[5], 9.81, rel_tol=1e-12)


def test_thrust_tilted_by_roll_pushes_east():
    # positive roll (right side down) with thrust along -z_body accelerates toward +y (east)
    plant = RigidBodyPlant(AirframeParams())
    x = _state(euler=(0.2, 0.0, 0.0), rates=(0.0, 0.0, 0.0))
    d = plant.derivative(x, 9.81, 0.0, 0.0, 0.0)
    assert d[4] > 0 and abs(d[3]) < 1e-12
