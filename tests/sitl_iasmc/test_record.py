"""The flight record: the join of the two sides' rows (FlightRecord.from_parts), RowStore, save/load."""

import numpy as np
import pytest

from sitl_iasmc.record import CONTROLLER_COLUMNS, VEHICLE_COLUMNS, FlightRecord, RowStore, columns

DT_US = 5000
META = dict(scenario="s", controller="iasmc", seed=3, mode="realtime", control_dt_s=0.005, duration_s=1.0)


def side(widths, steps, mark):
    """Rows of `widths` at the given control steps; every value of step k's row is mark + k."""
    rows = [(k * DT_US * 1e-6, *([mark + k] * (sum(widths.values()) - 1))) for k in steps]
    return columns(rows, widths)


def test_lockstep_rows_join_one_for_one():
    rec = FlightRecord.from_parts(
        side(VEHICLE_COLUMNS, range(10), 0), side(CONTROLLER_COLUMNS, range(10), 1000), **META
    )
    assert len(rec.t_s) == 10
    np.testing.assert_array_equal(rec.gain[:, 0], 1000 + np.arange(10))
    np.testing.assert_array_equal(rec.eta_true[:, 2], np.arange(10))
    assert set(rec.data) == set(VEHICLE_COLUMNS) | set(CONTROLLER_COLUMNS)
    assert rec.seed == 3 and rec.mode == "realtime"


def test_steps_the_controller_missed_hold_its_previous_row():
    # samples 3, 4 and 7 never reached the controller: the rotors held its previous command
    answered = [0, 1, 2, 5, 6, 8, 9]
    rec = FlightRecord.from_parts(side(VEHICLE_COLUMNS, range(10), 0), side(CONTROLLER_COLUMNS, answered, 1000), **META)
    np.testing.assert_array_equal(rec.torque_cmd[:, 1], 1000 + np.array([0, 1, 2, 2, 2, 5, 6, 6, 8, 9]))
    np.testing.assert_array_equal(rec.t_s, np.arange(10) * DT_US * 1e-6)  # the vehicle's steps, every one
    np.testing.assert_array_equal(rec.rate_true[:, 0], np.arange(10))


def test_steps_after_the_controllers_last_row_are_dropped():
    # the vehicle flew on alone (a failsafe, or the end) after step 6
    rec = FlightRecord.from_parts(side(VEHICLE_COLUMNS, range(10), 0), side(CONTROLLER_COLUMNS, range(7), 1000), **META)
    assert len(rec.t_s) == 7 and rec.t_s[-1] == pytest.approx(0.030)
    assert all(len(v) == 7 for v in rec.data.values())


def test_an_answer_to_a_sample_never_flown_is_ignored():
    rec = FlightRecord.from_parts(side(VEHICLE_COLUMNS, range(5), 0), side(CONTROLLER_COLUMNS, range(6), 1000), **META)
    assert len(rec.t_s) == 5 and rec.sliding[-1, 0] == 1004


def test_rows_at_times_the_vehicle_never_sampled_are_refused():
    ctl = side(CONTROLLER_COLUMNS, range(10), 1000)
    ctl["t_s"] = ctl["t_s"] + 0.001  # another flight's clock
    with pytest.raises(ValueError, match="do not share their control steps"):
        FlightRecord.from_parts(side(VEHICLE_COLUMNS, range(10), 0), ctl, **META)
    with pytest.raises(ValueError, match="recorded no control steps"):
        FlightRecord.from_parts(side(VEHICLE_COLUMNS, range(10), 0), side(CONTROLLER_COLUMNS, [], 0), **META)


def test_row_store_keeps_rows_and_the_record_saves_and_loads(tmp_path):
    store = RowStore(sum(VEHICLE_COLUMNS.values()))
    for k in range(4):
        store.append((k * 0.005, *([float(k)] * (store.width - 1))))
    assert len(store) == 4
    veh = columns(store, VEHICLE_COLUMNS)
    assert veh["thrust_applied"].shape == (4,) and veh["eta_true"].shape == (4, 3)
    rec = FlightRecord.from_parts(veh, side(CONTROLLER_COLUMNS, range(4), 1000), **META)
    rec.save(tmp_path / "r.npz")
    back = FlightRecord.load(tmp_path / "r.npz")
    assert (back.scenario, back.controller, back.seed, back.control_dt_s) == ("s", "iasmc", 3, 0.005)
    for k, v in rec.data.items():
        np.testing.assert_array_equal(back.data[k], v)
    with pytest.raises(AttributeError):
        back.no_such_column  # noqa: B018
    store.clear()
    assert len(store) == 0
