import numpy as np

from sitl_iasmc.allocation import Mixer
from sitl_iasmc.params import load_params
from sitl_iasmc.samples import ActuatorCommand
from vehicle.model import VehicleModel
from vehicle.rotors import Rotors


def _mixer():
    p = load_params("paper-attitude")
    return Mixer.from_params(p.airframe, p.rotor)


def test_transport_delay_is_exact():
    mixer = _mixer()
    rotors = Rotors(mixer, 0.008, 0.0, (2.0e5,) * 4)
    rotors.command(5000, (3.0e5,) * 4)
    assert rotors.speeds_sq(12_000, 0.001) == (2.0e5,) * 4
    assert rotors.speeds_sq(13_000, 0.001) == (3.0e5,) * 4


def test_motor_lag_is_first_order_on_speed():
    mixer = _mixer()
    rotors = Rotors(mixer, 0.0, 0.02, (400.0**2,) * 4)
    rotors.command(0, (600.0**2,) * 4)
    w = [np.sqrt(rotors.speeds_sq(k * 1000, 0.001)[0]) for k in range(20)]  # 20 ms = one time constant
    assert abs(w[-1] - (600 - 200 * np.exp(-1.0))) < 1e-6
    assert all(b > a for a, b in zip(w, w[1:]))


def test_speeds_are_clipped():
    mixer = _mixer()
    rotors = Rotors(mixer, 0.0, 0.0, (2.0e5,) * 4)
    rotors.command(0, (0.0, 1e9, 2.0e5, 2.0e5))
    assert rotors.speeds_sq(0, 0.001) == (100.0**2, 900.0**2, 2.0e5, 2.0e5)


def test_bad_commands_are_counted_and_never_applied():
    v = VehicleModel(load_params("paper-attitude"))
    before = v.rotors._target_sq
    for controls in [
        (float("nan"), 0.3, 0.3, 0.3),
        (float("inf"), 0.3, 0.3, 0.3),
        (1.5, 0.3, 0.3, 0.3),
        (-0.1, 0.3, 0.3, 0.3),
    ]:
        assert not v.actuate(ActuatorCommand(0, controls))
    assert not v.actuate(ActuatorCommand(0, (0.3,) * 4, output="bogus"))
    assert v.rejected_commands == 5
    for _ in range(3):
        v.advance()
    assert v.rotors._target_sq == before


def test_torques_format_mixes_on_the_vehicle():
    p = load_params("paper-attitude", overrides=["actuator.delay_s=0", "disturbance.model=none"])
    v = VehicleModel(p)
    hover_frac = 9.81 / (4 * p.airframe.thrust_coeff_n_s2 * 900.0**2)
    assert v.actuate(ActuatorCommand(0, (0.1, 0.0, 0.0, hover_frac), output="torques"))
    v.advance()
    np.testing.assert_allclose(v.applied_wrench, (9.81, 0.1 * 0.25, 0.0, 0.0), atol=1e-9)
