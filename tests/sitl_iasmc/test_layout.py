"""One table per side (sitl_iasmc/layout.py) makes the record rows, the DEBUG_FLOAT_ARRAY and the rows a
received array carries; the wire order is the one the README and link/telemetry.py document."""

import re
from dataclasses import replace

import numpy as np
import pytest

from sitl_iasmc import layout, record
from sitl_iasmc.link import telemetry
from sitl_iasmc.link.mavlink import MAV
from tests.steps import flight_steps

# the documented wire order (README "the controller sends ...", link/telemetry.py): scripts index by it
CONTROLLER_WIRE = {
    "sliding": (0, 3),
    "gain": (3, 6),
    "torque_cmd": (6, 9),
    "rate_d": (9, 12),
    "eta_ekf": (12, 15),
    "bias_ekf": (15, 18),
    "turnaround_us": (18, 19),
    "eta_d": (19, 22),
    "eta_fb": (22, 25),
    "eta_gyro": (25, 28),
    "rate_meas": (28, 31),
    "saturated": (31, 34),
}
VEHICLE_WIRE = {
    "torque_applied": (0, 3),
    "thrust_applied": (3, 4),
    "bias_true": (4, 7),
    "eta_true": (7, 10),
    "rate_true": (10, 13),
}


def _slots(lay):
    return {name: (o.start, o.stop) for name, o in lay.offsets.items()}


def test_the_wire_order_is_the_documented_one():
    assert (layout.CONTROLLER.name, layout.CONTROLLER.array_id) == ("IASMC", 1)
    assert (layout.VEHICLE.name, layout.VEHICLE.array_id) == ("VEHICLE", 2)
    assert list(_slots(layout.CONTROLLER).items()) == list(CONTROLLER_WIRE.items())
    assert list(_slots(layout.VEHICLE).items()) == list(VEHICLE_WIRE.items())
    # and telemetry.py's docstring says the same slots in the same order
    doc = telemetry.__doc__
    ctl_doc, veh_doc = doc.split("Vehicle:")
    for text, lay in ((ctl_doc, layout.CONTROLLER), (veh_doc, layout.VEHICLE)):
        slots = [(int(a), int(b) if b else int(a) + 1) for a, b in re.findall(r"\[(\d+)(?::(\d+))?\]", text)]
        assert slots == list(_slots(lay).values()), lay.name


def _flight(controller="iasmc", steps=400):
    return flight_steps(controller, steps)


def test_every_signal_reads_its_width_and_the_rows_are_the_record_columns():
    for (status, turnaround), (truth, bias, wrench) in _flight(steps=5):
        for lay, env in (
            (layout.CONTROLLER, {"status": status, "turnaround_us": turnaround}),
            (layout.VEHICLE, {"truth": truth, "bias_true": bias, "wrench": wrench}),
        ):
            for s in lay.signals:
                v = eval(s.read, {}, env)
                assert (1 if np.isscalar(v) else len(v)) == s.width, (lay.name, s.name)
        row = layout.CONTROLLER.record_row(status)
        assert len(row) == layout.CONTROLLER.record_width == sum(record.CONTROLLER_COLUMNS.values())
        cols = record.columns([row], layout.CONTROLLER.record_columns)
        assert cols["t_s"][0] == status.time_usec * 1e-6
        assert tuple(cols["gain"][0]) == status.rate.gain and tuple(cols["eta_d"][0]) == status.setpoint.eta
        assert tuple(cols["rate_meas"][0]) == status.gyro_raw and "turnaround_us" not in cols  # not recorded
        vcols = record.columns([layout.VEHICLE.record_row(truth, bias, wrench)], record.VEHICLE_COLUMNS)
        # the wrench is U1..U4 (thrust first): the record splits it into torque and thrust
        assert tuple(vcols["torque_applied"][0]) == tuple(wrench[1:4]) and vcols["thrust_applied"][0] == wrench[0]


def test_a_sent_array_comes_back_as_the_record_row_within_float32():
    mav = MAV.MAVLink(None, 1, 1)
    sides = []
    for ctl, veh in _flight("smc", steps=300):
        for lay, sources, msg in (
            (layout.CONTROLLER, ctl, telemetry.message(layout.CONTROLLER, *ctl)),
            (layout.VEHICLE, veh, telemetry.message(layout.VEHICLE, *veh)),
        ):
            got = mav.decode(bytearray(msg.pack(mav)))
            assert (got.name, got.array_id, got.time_usec) == (lay.name, lay.array_id, sources[0].time_usec)
            if lay is layout.CONTROLLER:
                assert got.data[lay.offsets["turnaround_us"]] == [sources[1]]
            live = lay.record_row(*sources) if lay is layout.VEHICLE else lay.record_row(sources[0])
            rebuilt = lay.row_from_telemetry(got.time_usec, got.data)
            np.testing.assert_allclose(rebuilt, live, rtol=2e-7, atol=1e-30)
            assert rebuilt[0] == live[0]  # time is exact
            sides.append(lay.name)
    assert sides.count("IASMC") == sides.count("VEHICLE") == 300


def test_a_reordered_table_moves_record_and_wire_together():
    rev = replace(layout.CONTROLLER, signals=layout.CONTROLLER.signals[::-1])
    assert rev.offsets["saturated"] == slice(0, 3) and rev.offsets["sliding"] == slice(31, 34)
    for ctl, _ in _flight(steps=3):
        t, data = rev.telemetry(*ctl)
        assert len(data) == 58 and data[0:3] == list(ctl[0].rate.saturated)
        normal = record.columns([layout.CONTROLLER.record_row(ctl[0])], layout.CONTROLLER.record_columns)
        reordered = record.columns([rev.row_from_telemetry(t, data)], rev.record_columns)
        assert normal.keys() == reordered.keys()
        for k in normal:
            np.testing.assert_array_equal(normal[k], reordered[k])


def test_a_bad_table_is_refused_naming_it():
    s = layout.VEHICLE.signals
    with pytest.raises(ValueError, match="VEHICLE: signal names must be unique"):
        replace(layout.VEHICLE, signals=(*s, s[0]))
    with pytest.raises(ValueError, match="do not fit DEBUG_FLOAT_ARRAY's 58"):
        replace(layout.VEHICLE, signals=(*s, layout.Signal("wide", "-", 50, "bias_true")))
