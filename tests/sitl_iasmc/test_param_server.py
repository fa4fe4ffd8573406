"""The parameter protocol, served on typed messages with explicit times: no sockets."""

import math
from types import SimpleNamespace

import pytest

from sitl_iasmc.control.pipeline import FlightController
from sitl_iasmc.messages import ParamRequestList, ParamRequestRead, ParamSet, ParamValue, StatusText
from sitl_iasmc.param_server import Param, ParamServer, tuple_param
from sitl_iasmc.tuning import controller_params
from vehicle.autopilot import Autopilot
from vehicle.parameters import vehicle_params
from vehicle.streams import StreamRates

ME = (1, 191)


def server():
    obj = SimpleNamespace(gain=(1.0, 2.0, 3.0), limit=0.5)
    params = [
        tuple_param("G_R", obj, "gain", 0, 0.0, 10.0),
        tuple_param("G_DEG_P", obj, "gain", 1, 0.0, 1000.0, scale=180 / math.pi),
        Param("LIM", lambda: obj.limit, lambda v: setattr(obj, "limit", v), 0.1, 1.0),
    ]
    return ParamServer(params, *ME), obj


def test_list_read_by_name_and_by_index():
    s, _ = server()
    values = s.handle(ParamRequestList(ME), 0.0)
    assert [(v.name, v.index, v.count) for v in values] == [("G_R", 0, 3), ("G_DEG_P", 1, 3), ("LIM", 2, 3)]
    assert s.handle(ParamRequestRead("LIM", -1, ME), 0.0) == [ParamValue("LIM", 0.5, 3, 2)]
    assert s.handle(ParamRequestRead("", 0, ME), 0.0)[0].name == "G_R"
    assert s.handle(ParamRequestRead("", 7, ME), 0.0) == [] and s.handle(ParamRequestRead("NOPE", -1, ME), 0.0) == []
    assert s.handle(ParamRequestList((0, 0)), 0.0)  # broadcast: answered


def test_a_set_applies_live_and_answers_the_new_value():
    s, obj = server()
    (v,) = s.handle(ParamSet("G_DEG_P", 90.0, ME), 0.0)
    assert v.value == pytest.approx(90.0) and obj.gain[1] == pytest.approx(math.pi / 2)
    assert s.applied_sets == 1 and s.rejected_sets == 0


@pytest.mark.parametrize(
    "value, why", [(float("nan"), "not finite"), (float("inf"), "not finite"), (11.0, "range 0..10")]
)
def test_a_bad_set_is_answered_with_the_unchanged_value_and_a_reason(value, why):
    s, obj = server()
    value_msg, text = s.handle(ParamSet("G_R", value, ME), 0.0)
    assert value_msg.value == 1.0 and obj.gain[0] == 1.0
    assert isinstance(text, StatusText) and why in text.text and s.rejected_sets == 1


def test_refusals_are_told_five_times_a_second_and_all_counted():
    s, _ = server()
    told = [len(s.handle(ParamSet("NOPE", 1.0, ME), 0.01 * i)) for i in range(50)]  # 0.5 s of a flood
    assert sum(told) == 5 and s.rejected_sets == 50
    assert s.handle(ParamSet("NOPE", 1.0, ME), 1.2)  # a second later: told again


def test_requests_for_another_component_are_counted_not_answered():
    s, obj = server()
    assert s.handle(ParamSet("G_R", 5.0, (1, 1)), 0.0) == [] and obj.gain[0] == 1.0
    assert s.handle(ParamRequestList((2, 191)), 0.0) == []
    assert s.not_for_us == 2


def test_names_are_unique_and_at_most_16_characters():
    with pytest.raises(ValueError, match="longer than 16"):
        Param("X" * 17, lambda: 0.0, lambda _v: None, 0, 1)
    p = Param("A", lambda: 0.0, lambda _v: None, 0, 1)
    with pytest.raises(ValueError, match="duplicate"):
        ParamServer([p, p], *ME)


def test_the_processes_parameter_tables_build(paper):
    names = {p.name for p in controller_params(FlightController(paper, "iasmc"))}
    assert {"OL_KP_R", "SM_GAM_P", "SM_KMAX_R", "CTL_TAU_Y", "OL_RATE_MAX"} <= names
    ap, streams = Autopilot(), StreamRates({115: 20_000, 30: 20_000, 32: 33_333})
    s = ParamServer(vehicle_params(ap, streams), 1, 1)
    assert {p.name for p in s.params} == {"COM_OF_LOSS_T", "SR_HIL_HZ", "SR_ATT_HZ", "SR_POS_HZ"}
    s.handle(ParamSet("SR_HIL_HZ", 10.0, (1, 1)), 0.0)
    s.handle(ParamSet("SR_POS_HZ", 0.0, (1, 1)), 0.0)
    s.handle(ParamSet("COM_OF_LOSS_T", 0.3, (1, 1)), 0.0)
    assert streams.interval_us[115] == 100_000 and streams.interval_us[32] == -1 and ap.offboard_loss_timeout_s == 0.3
