"""Gains change only through each controller's gains API: validated, and in effect at the next update."""

import pytest

from sitl_iasmc.control import registry
from sitl_iasmc.control.pipeline import FlightController
from sitl_iasmc.link import wire
from sitl_iasmc.params import ParamError, load_params
from sitl_iasmc.tuning import controller_params
from vehicle.model import VehicleModel

CONTROLLERS = registry.names()


# one key per controller section, and the outer loop's, each with a value unlike the default
CHANGES = {
    "iasmc": ("iasmc", "gamma", (7.0, 3.0, 5.0)),
    "smc": ("smc", "k", (1.5, 2.5, 2.0)),
    "pid": ("pid", "kp_per_s", (25.0, 35.0, 15.0)),
    "esmc": ("esmc", "observer_bandwidth_rad_s", (50.0, 60.0, 40.0)),
}


def fly(fc: FlightController, params, steps: int, change_at: int | None = None, change=None):
    """Commands of a short in-process flight; `change` (section, key, value) applied through the API."""
    vehicle = VehicleModel(params, params.scenario.seed)
    commands = []
    for k in range(steps):
        if k == change_at:
            section, key, value = change
            fc.set_gains(section, **{key: value})
        imu, attitude, _ = vehicle.sense()
        cmd = wire.command(fc.step(wire.imu(imu), wire.attitude(attitude) if attitude else None))
        vehicle.actuate(cmd)
        vehicle.advance()
        commands.append(cmd.controls)
    return commands


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_set_gains_before_the_flight_flies_exactly_like_set(controller):
    section, key, value = CHANGES[controller]
    text = ",".join(str(v) for v in value)
    with_set = load_params(overrides=[f"{section}.{key}={text}", "scenario.duration_s=1"])
    default = load_params(overrides=["scenario.duration_s=1"])
    a = fly(FlightController(with_set, controller), with_set, 200)
    b = fly(FlightController(default, controller), default, 200, change_at=0, change=(section, key, value))
    c = fly(FlightController(default, controller), default, 200)
    assert a == b  # bit for bit
    assert a != c  # and the change mattered


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_the_outer_loop_gains_too(controller):
    with_set = load_params(overrides=["outer_loop.kp=4,5,6", "scenario.duration_s=0.5"])
    default = load_params(overrides=["scenario.duration_s=0.5"])
    a = fly(FlightController(with_set, controller), with_set, 100)
    b = fly(FlightController(default, controller), default, 100, 0, ("outer_loop", "kp", (4.0, 5.0, 6.0)))
    assert a == b


def test_bad_gains_are_refused_with_the_key_named_and_the_old_gains_kept():
    fc = FlightController(load_params(), "iasmc")
    before = fc.gains("iasmc")
    with pytest.raises(ParamError, match=r"iasmc.gamma .*must be >= 0"):
        fc.set_gains("iasmc", gamma=(-1.0, 1.0, 1.0))
    with pytest.raises(ParamError, match=r"iasmc.k_init\[0\] \(5.0\) must not exceed iasmc.k_max\[0\]"):
        fc.set_gains("iasmc", k_init=(5.0, 0.2, 0.3))
    with pytest.raises(ParamError, match=r"did you mean iasmc.gamma"):
        fc.set_gains("iasmc", gama=(1.0, 1.0, 1.0))
    with pytest.raises(ParamError, match=r"\[pid\] holds no gains of the iasmc controller"):
        fc.set_gains("pid", kd=(0.1, 0.1, 0.1))
    assert fc.gains("iasmc") == before


def test_a_new_smc_gain_acts_at_the_next_update():
    """Reproduced bug: SM_KMAX_* read back the new value while the SMC kept k from its last reset()."""
    fc = FlightController(load_params(), "smc")
    (kmax_r,) = [p for p in controller_params(fc) if p.name == "SM_KMAX_P"]
    loop = fc.rate_loop
    before = loop.update((0.0, 0.0, 0.0), (1e-3, 0.0, 0.0), (0.0, 0.0, 0.0), 0.005)[0]
    kmax_r.set(5.0)
    assert kmax_r.get() == 5.0 and fc.gains("smc").k[0] == 5.0
    loop.reset()
    after = loop.update((0.0, 0.0, 0.0), (1e-3, 0.0, 0.0), (0.0, 0.0, 0.0), 0.005)[0]
    j = load_params().airframe.inertia_kg_m2[0]
    assert after - before == pytest.approx(j * (5.0 - 2.0), rel=1e-9)  # the switching torque J k, k now 5


def test_a_lowered_k_max_caps_the_adapted_gain_at_once():
    fc = FlightController(load_params(), "iasmc")
    fc.rate_loop.k = [1.5, 1.5, 1.5]
    fc.set_gains("iasmc", k_max=(1.0, 2.0, 1.2), k_init=(0.2, 0.2, 0.3))
    assert fc.rate_loop.k == [1.0, 1.5, 1.2]


def test_the_torques_output_refuses_a_limit_above_its_scale():
    """Reproduced bug: CTL_TAU_* above actuator.torque_limit_nm made `torques` controls exceed 1."""
    torques = FlightController(load_params(), "iasmc", "torques")
    (tau_r,) = [p for p in controller_params(torques) if p.name == "CTL_TAU_R"]
    assert tau_r.hi == pytest.approx(0.25)  # the parameter protocol refuses more
    with pytest.raises(ParamError, match="above actuator.torque_limit_nm"):
        torques.set_torque_limit((0.5, 0.25, 0.4))
    torques.set_torque_limit((0.1, 0.25, 0.4))  # lowering is fine
    assert torques.torque_limit_nm == (0.1, 0.25, 0.4)
    motors = FlightController(load_params(), "iasmc", "motors")
    motors.set_torque_limit((0.5, 0.5, 0.5))  # the mixer desaturates what the rotors cannot give
    assert motors.torque_limit_nm == (0.5, 0.5, 0.5)


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_every_controller_parameter_reads_back_what_was_set(controller):
    fc = FlightController(load_params(), controller)
    for p in controller_params(fc):
        value = p.lo + 0.37 * (min(p.hi, 50.0) - p.lo)
        if p.name.startswith("SM_KMAX") and controller == "iasmc":
            value = max(value, 0.3)  # k_max must stay above k_init
        p.set(value)
        assert p.get() == pytest.approx(value), p.name
