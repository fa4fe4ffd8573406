"""A live PARAM_SET over a real socket changes a controller's next torque exactly as its gains API does,
and the gains API before the first step flies exactly as `--set` (tests/sitl_iasmc/control/test_gains.py):
so a parameter set mid-flight is `--set` from that step on. For every controller."""

import pytest

from sitl_iasmc.control import registry
from sitl_iasmc.control.pipeline import FlightController
from sitl_iasmc.link import codec, wire
from sitl_iasmc.link.endpoint import Endpoint
from sitl_iasmc.mavconst import CONTROLLER_COMPID, MAV_AUTOPILOT_PX4, MAV_TYPE_QUADROTOR, VEHICLE_COMPID, VEHICLE_SYSID
from sitl_iasmc.messages import Heartbeat, ParamSet, ParamValue
from sitl_iasmc.orchestra import free_udp_port
from sitl_iasmc.params import load_params
from sitl_iasmc.tuning import RATE_LOOP_PARAMS, controller_params
from tests.integration.peers import processes
from vehicle.model import VehicleModel

CONTROLLERS = registry.names()


pytestmark = pytest.mark.timeout(180)
SET_AT = 40  # the step before which the parameter is set


def _the_change(fc: FlightController) -> tuple[str, float]:
    """A gain of this controller's own section, and a value unlike its current one."""
    prefix = RATE_LOOP_PARAMS[fc.rate_loop.section][0][0]
    (param,) = [p for p in controller_params(fc) if p.name == f"{prefix}_P"]
    value = param.get() * 1.7 if param.get() * 1.7 <= param.hi else (param.lo + param.get()) / 2
    return param.name, value


def _answer(ep: Endpoint, sample: list, t_usec: int):
    """The controller's command echoing the sample at t_usec, the sample resent until it comes (as the
    vehicle's lockstep does: the first ones go out while the controller process still starts)."""
    for _ in range(300):
        ep.send(*sample)
        for m in ep.receive(0.1):
            if m.get_type() == "SET_ACTUATOR_CONTROL_TARGET" and m.time_usec == t_usec:
                return codec.msg_to_command(m)
    raise AssertionError(f"no answer to the sample at {t_usec} us")


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_a_live_parameter_set_changes_the_next_torque_as_the_gains_api_does(controller):
    params = load_params("paper-attitude", overrides=["scenario.duration_s=1"])
    reference = FlightController(params, controller)  # in-process, fed the very same float32 samples
    untouched = FlightController(params, controller)
    name, value = _the_change(reference)
    port = free_udp_port()
    with processes() as spawn:
        spawn("controller", "--connect", f"udpin:127.0.0.1:{port}", "--gcs", "none", "--controller", controller)
        ep = Endpoint(f"udpout:127.0.0.1:{port}", VEHICLE_SYSID, VEHICLE_COMPID)  # we are the vehicle
        ep.send(Heartbeat(MAV_TYPE_QUADROTOR, MAV_AUTOPILOT_PX4))
        vehicle = VehicleModel(params, params.scenario.seed)
        changed_any = False
        for k in range(SET_AT + 60):
            if k == SET_AT:
                ep.send(ParamSet(name, value, (VEHICLE_SYSID, CONTROLLER_COMPID)))
                for _ in range(100):
                    got = [m for m in ep.receive_typed(0.05) if isinstance(m, ParamValue) and m.name == name]
                    if got:
                        break
                assert got and got[-1].value == pytest.approx(value, rel=1e-6), got
                (p,) = [q for q in controller_params(reference) if q.name == name]
                p.set(got[-1].value)  # the value the controller holds now (float32 on the wire)
            imu, attitude, _ = vehicle.sense()
            imu_w, att_w = wire.imu(imu), wire.attitude(attitude) if attitude is not None else None
            sample = [*([codec.attitude_to_msg(attitude)] if attitude is not None else []), codec.imu_to_msg(imu)]
            live = wire.command(_answer(ep, sample, imu.time_usec))
            expected = wire.command(reference.step(imu_w, att_w))
            assert live.controls == expected.controls, (controller, k)  # bit for bit, before and after
            if k >= SET_AT and untouched.step(imu_w, att_w).controls != live.controls:
                changed_any = True
            elif k < SET_AT:
                untouched.step(imu_w, att_w)
            vehicle.actuate(live)
            vehicle.advance()
        assert changed_any, f"setting {name} = {value} changed nothing"
