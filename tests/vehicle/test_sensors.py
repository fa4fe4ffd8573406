"""The accelerometer's and magnetometer's signs and frames, as `VehicleModel.sense()` gives them with
their noise off: FRD body axes, NED world, R body -> world, so a world vector reads R^T v in the body.

The accelerometer reads specific force, (thrust + drag) / m in FRD: gravity does not show, so hovering
(thrust m g) it reads (0, 0, -g) whatever the tilt; forces fixed in the world (drag) show rotated by R^T."""

import math

import numpy as np
import pytest

from sitl_iasmc.params import load_params
from vehicle.model import VehicleModel
from vehicle.plant import RigidBodyPlant

FIELD_NED = (0.21, 0.0, 0.43)  # gauss: the default field, north and down
G = 9.81


def vehicle_at(attitude_deg=(0.0, 0.0, 0.0), drag_n_s_m=0.0):
    p = load_params(
        "paper-attitude",
        overrides=[
            "sensors.accel_noise_m_s2=[0,0,0]",
            "sensors.mag_noise_gauss=[0,0,0]",
            f"sensors.mag_field_ned_gauss=[{FIELD_NED[0]},{FIELD_NED[1]},{FIELD_NED[2]}]",
            f"initial.attitude_deg=[{attitude_deg[0]},{attitude_deg[1]},{attitude_deg[2]}]",
            f"airframe.linear_drag_n_s_m={drag_n_s_m}",
        ],
    )
    return VehicleModel(p, 1)


def body_from_ned(roll_deg, pitch_deg, yaw_deg):
    """R^T for R = Rz(yaw) Ry(pitch) Rx(roll), built here from the elementary rotations."""
    f, t, s = (math.radians(a) for a in (roll_deg, pitch_deg, yaw_deg))
    rx = np.array([[1, 0, 0], [0, math.cos(f), -math.sin(f)], [0, math.sin(f), math.cos(f)]])
    ry = np.array([[math.cos(t), 0, math.sin(t)], [0, 1, 0], [-math.sin(t), 0, math.cos(t)]])
    rz = np.array([[math.cos(s), -math.sin(s), 0], [math.sin(s), math.cos(s), 0], [0, 0, 1]])
    return (rz @ ry @ rx).T


def test_level_at_rest_with_thrust_m_g_the_accelerometer_reads_minus_g_on_z_and_gravity_does_not_show():
    v = vehicle_at()
    assert v.applied_wrench[0] == pytest.approx(G, rel=1e-12)  # the rotors start at hover
    imu, _, _ = v.sense()
    assert imu.accel_m_s2 == pytest.approx((0.0, 0.0, -G), abs=1e-12)  # FRD: up is -z; not (0, 0, 0)
    v.applied_wrench = (0.0, 0.0, 0.0, 0.0)  # no thrust: free fall, and the accelerometer reads nothing
    assert v.sense()[0].accel_m_s2 == pytest.approx((0.0, 0.0, 0.0), abs=1e-15)


@pytest.mark.parametrize("attitude", [(30.0, 0.0, 0.0), (-20.0, 15.0, 120.0)])
def test_tilted_the_hover_thrust_still_reads_along_body_minus_z(attitude):
    """Flying, the only force the accelerometer feels is the rotors' thrust, along the body's -z."""
    imu, _, _ = vehicle_at(attitude).sense()
    assert imu.accel_m_s2 == pytest.approx((0.0, 0.0, -G), abs=1e-12)


@pytest.mark.parametrize("roll_deg, y_sign", [(30.0, -1.0), (-30.0, 1.0)])
def test_rolled_a_force_fixed_in_the_world_moves_onto_body_y_with_the_rolls_sign(roll_deg, y_sign):
    """Falling at 2 m/s without thrust, linear drag 0.5 N s/m pushes up (world -z) with 1 N. Rolled +30 deg
    (right side down), world up is toward the body's left and top: y = -sin 30, z = -cos 30 (per kg)."""
    v = vehicle_at((roll_deg, 0.0, 0.0), drag_n_s_m=0.5)
    v.applied_wrench = (0.0, 0.0, 0.0, 0.0)
    x = v.state
    v.state = (*x[:3], 0.0, 0.0, 2.0, *x[6:])  # velocity NED: 2 m/s down
    ax, ay, az = v.sense()[0].accel_m_s2
    assert ax == pytest.approx(0.0, abs=1e-12)
    assert ay == pytest.approx(y_sign * 0.5 * 1.0, rel=1e-12)  # sin 30 deg x 1 N / 1 kg
    assert az == pytest.approx(-math.cos(math.radians(30.0)) * 1.0, rel=1e-12)


@pytest.mark.parametrize("attitude", [(0.0, 0.0, 0.0), (30.0, 0.0, 0.0), (-20.0, 15.0, 120.0), (10.0, -35.0, -60.0)])
def test_the_accelerometer_reads_what_the_plant_accelerates_less_gravity_in_the_body_frame(attitude):
    """The accelerometer's defining identity against the plant's own dynamics: f = R^T (a_ned - g e3),
    here with thrust off hover and a velocity the drag acts on."""
    v = vehicle_at(attitude, drag_n_s_m=0.3)
    v.applied_wrench = (7.5, 0.0, 0.0, 0.0)
    x = v.state
    v.state = (*x[:3], 1.5, -2.0, 0.7, *x[6:])
    a_ned = np.array(RigidBodyPlant(v.params.airframe).derivative(v.state, 7.5, 0.0, 0.0, 0.0)[3:6])
    want = body_from_ned(*attitude) @ (a_ned - np.array([0.0, 0.0, G]))
    np.testing.assert_allclose(v.sense()[0].accel_m_s2, want, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize(
    "attitude, want",
    [
        ((0.0, 0.0, 0.0), FIELD_NED),  # level, facing north: the NED field itself
        ((0.0, 0.0, 90.0), (0.0, -0.21, 0.43)),  # facing east: north is on the left (-y)
        ((0.0, 0.0, 180.0), (-0.21, 0.0, 0.43)),  # facing south: north behind
        ((0.0, 30.0, 0.0), (0.21 * math.cos(math.pi / 6) - 0.43 * 0.5, 0.0, 0.21 * 0.5 + 0.43 * math.cos(math.pi / 6))),
        ((90.0, 0.0, 0.0), (0.21, 0.43, 0.0)),  # rolled right 90 deg: down is to the right (+y)
    ],
)
def test_the_magnetometer_reads_the_ned_field_rotated_into_the_body(attitude, want):
    imu, _, _ = vehicle_at(attitude).sense()
    np.testing.assert_allclose(imu.mag_gauss, want, atol=1e-12)
    np.testing.assert_allclose(imu.mag_gauss, body_from_ned(*attitude) @ np.array(FIELD_NED), atol=1e-12)


def test_noise_on_the_readings_scatter_around_those_values():
    """(With the defaults' noise the same readings are near, not equal: the tests above had it off.)"""
    p = load_params("paper-attitude")
    imu, _, _ = VehicleModel(p, 1).sense()
    assert imu.accel_m_s2 != (0.0, 0.0, -G) and imu.mag_gauss != FIELD_NED
    np.testing.assert_allclose(imu.accel_m_s2, (0.0, 0.0, -G), atol=5 * max(p.sensors.accel_noise_m_s2))
    np.testing.assert_allclose(imu.mag_gauss, p.sensors.mag_field_ned_gauss, atol=5 * max(p.sensors.mag_noise_gauss))
