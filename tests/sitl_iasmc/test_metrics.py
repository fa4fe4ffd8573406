"""metrics.py on signals whose answers are known in closed form."""

import json
import math

import numpy as np
import pytest

from sitl_iasmc import metrics
from sitl_iasmc.record import CONTROLLER_COLUMNS, VEHICLE_COLUMNS, FlightRecord

DT = 0.005


def synthetic(duration_s=6.0, **columns) -> FlightRecord:
    """A record of zeros (every column the metrics read) with the given columns replaced."""
    n = int(round(duration_s / DT))
    t = np.arange(n) * DT
    data = {
        k: np.zeros(n) if w == 1 else np.zeros((n, w)) for k, w in {**VEHICLE_COLUMNS, **CONTROLLER_COLUMNS}.items()
    }
    data["t_s"] = t
    for k, fn in columns.items():
        data[k] = np.asarray(fn(t), dtype=float)
    return FlightRecord("synthetic", "iasmc", 1, "inprocess", DT, n * DT, data)


def per_axis(*fns):
    return lambda t: np.column_stack([f(t) for f in fns])


def test_torque_total_variation_of_a_sine_is_four_amplitudes_per_period():
    # TV over t >= 3 s, per second: a sine of amplitude A at f Hz travels 4 A per period
    amps, freqs = (0.01, 0.02, 0.05), (2.0, 5.0, 10.0)
    rec = synthetic(
        8.0, torque_cmd=per_axis(*(lambda t, a=a, f=f: a * np.sin(2 * np.pi * f * t) for a, f in zip(amps, freqs)))
    )
    tv = metrics.run_metrics(rec)["torque"]["tv_nm_s"]
    for got, a, f in zip(tv, amps, freqs):
        assert got == pytest.approx(4 * a * f, rel=0.01), (got, a, f)


def test_torque_total_variation_of_a_ramp_and_of_a_constant():
    rec = synthetic(6.0, torque_cmd=per_axis(lambda t: 0.1 * t, lambda t: -0.3 * t, lambda t: np.full_like(t, 0.2)))
    tau = rec.torque_cmd[rec.t_s >= 3.0]
    n = len(tau)
    tv = metrics.run_metrics(rec)["torque"]["tv_nm_s"]
    # sum |delta| = slope * dt * (n - 1) over a window of n * dt
    assert tv == pytest.approx([0.1 * (n - 1) / n, 0.3 * (n - 1) / n, 0.0], abs=1e-12)


def _sine(f, a=1.0):
    return lambda t: a * np.sin(2 * np.pi * f * t + 0.3)


def test_high_frequency_share_of_pure_sines_and_of_a_known_mix():
    # 8 s: a 5 s window at 200 Hz; Hann leakage across 20 Hz from 5 Hz or 60 Hz is far below 1e-3
    rec = synthetic(
        8.0,
        torque_cmd=per_axis(
            _sine(5.0), _sine(60.0), lambda t: _sine(5.0, 3.0)(t) + _sine(60.0, 1.0)(t)
        ),  # power 9 : 1 below : above
    )
    low, high, mix = metrics.run_metrics(rec)["torque"]["hf_share_20hz"]
    assert low < 1e-3
    assert high > 1 - 1e-3
    assert mix == pytest.approx(1 / 10, abs=2e-3)


def test_high_frequency_share_ignores_a_linear_trend_and_silence_has_none():
    t = np.arange(1000) * DT
    share = metrics.hf_share(
        np.column_stack([50.0 * t + _sine(5.0)(t), np.zeros(1000), 50.0 * t + _sine(60.0)(t)]), DT, 20.0
    )
    # a ramp 50x the sine's size, undetrended, would leak power across the whole spectrum
    assert share[0] < 1e-3 and share[1] == 0.0 and share[2] > 1 - 1e-3


def test_settle_time_is_the_first_sample_after_the_last_excursion():
    t = np.arange(0, 5, DT)
    inside_from_1s = np.where(t < 1.0, 2.0, 0.1)  # outside the band, then inside for good
    excursion_at_3s = np.where(np.abs(t - 3.0) < 0.01, -0.6, 0.0)  # inside, one late excursion
    never = 0.6 * np.ones_like(t)  # still outside at the end
    err = np.column_stack([inside_from_1s, excursion_at_3s, never])  # deg, desired - true

    def settle(err_deg):
        return metrics.angle_metrics(t, np.radians(err_deg), np.zeros_like(err_deg))["settle_0p5deg_s"]

    got = settle(err)
    assert got[0] == pytest.approx(1.0)
    last_out = t[np.abs(t - 3.0) < 0.01][-1]
    assert got[1] == pytest.approx(last_out + DT)
    assert got[2] is None  # never settles: null in metrics.json
    assert settle(np.zeros((len(t), 3))) == [0.0, 0.0, 0.0]  # always inside: the start


def test_angle_metrics_in_degrees_with_their_windows():
    # desired - true: 2 deg before t = 2 s, 0.3 deg after (roll); a 1 deg sine (pitch); yaw wraps
    def eta_d(t):
        return np.column_stack(
            [np.radians(np.where(t < 2.0, 2.0, 0.3)), np.radians(np.sin(2 * np.pi * t)), np.full_like(t, np.pi - 0.001)]
        )

    def eta_true(t):
        return np.column_stack([np.zeros_like(t), np.zeros_like(t), np.full_like(t, -np.pi + 0.001)])

    rec = synthetic(6.0, eta_d=eta_d, eta_true=eta_true)
    a = metrics.run_metrics(rec)["angles"]
    assert a["rmse_after_2s_deg"][0] == pytest.approx(0.3)
    assert a["rmse_deg"][0] == pytest.approx(math.sqrt((2 * 4 + 4 * 0.09) / 6), rel=1e-3)
    assert a["rmse_after_2s_deg"][1] == pytest.approx(1 / math.sqrt(2), rel=1e-3)
    assert a["max_abs_after_2s_deg"][1] == pytest.approx(1.0, rel=1e-3)
    assert a["rmse_deg"][2] == pytest.approx(math.degrees(0.002))  # wrapped: 0.11 deg, not 360
    assert a["settle_0p5deg_s"][0] == pytest.approx(2.0) and a["settle_0p5deg_s"][2] == 0.0
    # the 1 deg sine leaves the band every half period: it settles only after its last excursion
    assert a["settle_0p5deg_s"][1] == pytest.approx(5 + 11 / 12, abs=DT)


def test_estimate_errors_rmse_mae_bias_std():
    # EKF error +0.5 deg always; gyro-only error alternating +-1 deg around +0.2
    n = int(6.0 / DT)
    alt = np.where(np.arange(n) % 2 == 0, 1.0, -1.0)
    rec = synthetic(
        6.0,
        eta_ekf=lambda t: np.radians(np.full((len(t), 3), 0.5)),
        eta_gyro=lambda t: np.radians(np.column_stack([alt[: len(t)] + 0.2] * 3)),
    )
    m = metrics.run_metrics(rec)
    assert m["ekf"]["rmse_deg"] == pytest.approx([0.5] * 3)
    assert m["ekf"]["bias_deg"] == pytest.approx([0.5] * 3) and m["ekf"]["std_deg"] == pytest.approx([0] * 3, abs=1e-12)
    assert m["gyro_only"]["bias_deg"] == pytest.approx([0.2] * 3)
    assert m["gyro_only"]["std_deg"] == pytest.approx([1.0] * 3)
    assert m["gyro_only"]["rmse_deg"] == pytest.approx([math.sqrt(1.04)] * 3)
    assert m["gyro_only"]["mae_deg"] == pytest.approx([1.0] * 3)  # (1.2 + 0.8) / 2


def test_rates_effort_sliding_gains_and_saturation():
    rec = synthetic(
        6.0,
        rate_d=lambda t: np.column_stack([np.radians(np.where(t < 2, 10.0, 1.0)), np.zeros_like(t), np.zeros_like(t)]),
        torque_applied=lambda t: np.column_stack([np.full_like(t, 0.03), np.full_like(t, 0.04), np.zeros_like(t)]),
        sliding=lambda t: np.column_stack([np.where(t < 3, 3.0, 0.0), np.where(t < 3, 4.0, 0.1), np.zeros_like(t)]),
        gain=lambda t: np.column_stack([np.minimum(t, 2.0), np.full_like(t, 0.5), 3.0 - t / 6]),
        saturated=lambda t: np.column_stack([t < 1.5, np.zeros_like(t), np.ones_like(t)]),
    )
    m = metrics.run_metrics(rec)
    assert m["rates"]["rmse_after_2s_deg_s"] == pytest.approx([1.0, 0, 0])
    assert m["rates"]["rmse_deg_s"][0] == pytest.approx(math.sqrt((2 * 100 + 4) / 6), rel=1e-3)
    assert m["torque"]["effort_mean_after_3s_nm"] == pytest.approx(0.05)  # |(0.03, 0.04, 0)|
    assert m["sliding"]["norm_peak"] == pytest.approx(5.0) and m["sliding"]["norm_mean_after_3s"] == pytest.approx(0.1)
    assert m["gains"]["k_max_seen"] == pytest.approx([2.0, 0.5, 3.0])
    assert m["gains"]["k_final"] == pytest.approx([2.0, 0.5, 3.0 - (6.0 - DT) / 6])
    assert m["torque"]["saturated_fraction"] == pytest.approx([0.25, 0.0, 1.0])


def test_windows_a_short_run_lacks_are_null_not_zero_and_the_document_is_json():
    rec = synthetic(1.5, eta_d=lambda t: np.full((len(t), 3), 0.01))
    m = metrics.run_metrics(rec, wall_s=0.1)
    assert m["angles"]["rmse_after_2s_deg"] == [None] * 3 and m["angles"]["max_abs_after_2s_deg"] == [None] * 3
    assert m["rates"]["rmse_after_2s_deg_s"] == [None] * 3
    assert m["torque"]["tv_nm_s"] == [None] * 3 and m["torque"]["hf_share_20hz"] == [None] * 3
    assert m["torque"]["effort_mean_after_3s_nm"] is None and m["sliding"]["norm_mean_after_3s"] is None
    assert m["angles"]["rmse_deg"][0] == pytest.approx(math.degrees(0.01))  # the whole-run ones are there
    assert m["timing"]["steps"] == 300 and m["timing"]["realtime_factor"] == pytest.approx(15.0)
    doc = json.loads(json.dumps(metrics.document([m]), allow_nan=False))  # null, never NaN, in the file
    assert doc["schema"] == metrics.SCHEMA
    assert metrics.value(m, "angles", "rmse_after_2s_deg") == [None] * 3
    assert math.isnan(metrics.value(m, "torque", "effort_mean_after_3s_nm"))
    assert math.isnan(metrics.value({"gains": None}, "gains", "k_final"))  # attitude-target: a null group
    assert "timing" not in metrics.without_timing(metrics.document([m]))["runs"][0]
