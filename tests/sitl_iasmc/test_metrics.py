"""metrics.py on signals whose answers are known in closed form."""

import json
import math

import numpy as np
import pytest

from sitl_iasmc import metrics
from sitl_iasmc.record import CONTROLLER_COLUMNS, VEHICLE_COLUMNS, FlightRecord
from sitl_iasmc.sweep.task import flatten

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


# --- loss of control and the inner loop's oscillation (params.lost_control; docs/architecture.md, section 7) ---


def test_an_8p7_hz_limit_cycle_reads_as_oscillation_and_a_0p1_hz_tracking_torque_does_not():
    # 12 s: the 9 s after 3 s at 200 Hz give 1/9 Hz bins; 8.7 Hz lies 0.033 Hz from the bin at 8.667 Hz
    rec = synthetic(
        12.0,
        torque_cmd=per_axis(_sine(8.7, 0.2), _sine(0.1, 0.01), lambda t: np.zeros_like(t)),
    )
    torque = metrics.run_metrics(rec)["torque"]
    cycle, tracking, silence = zip(torque["osc_peak_hz"], torque["osc_peak_share"])
    assert cycle[0] == pytest.approx(8.7, abs=1 / 18) and cycle[1] > 0.99
    assert tracking[1] < 0.01  # the 0.1 Hz sine leaks nothing into 1-20 Hz through the Hann window
    assert silence == (None, 0.0)  # no power: no peak, and none of it there


def test_oscillation_share_is_the_power_at_the_peak_above_1_hz_over_all_of_it():
    t = np.arange(1800) * DT  # 9 s
    mix = _sine(3.0, 2.0)(t) + _sine(12.0, 1.0)(t) + _sine(40.0, 1.0)(t)  # power 4 : 1 in the band, 1 above
    rng = np.random.default_rng(1)
    broadband = np.cumsum(rng.standard_normal(len(t))) * 0.01 + rng.standard_normal(len(t))  # no one frequency
    slow, fast = _sine(0.5)(t), _sine(0.5)(t) + _sine(25.0, 0.5)(t)
    spec = metrics.spectrum(np.column_stack([mix, slow, broadband, fast]), DT)
    assert spec[0, 1] == pytest.approx(3.0) and spec[0, 2] == pytest.approx(4 / 6, abs=2e-3)
    assert spec[0, 0] == pytest.approx(1 / 6, abs=2e-3)  # hf_share_20hz, the same spectrum
    assert spec[1, 2] < 1e-3  # 0.5 Hz: below the band, no peak of power in it
    assert spec[3, 1] == pytest.approx(25.0) and 0.15 < spec[3, 2] < 0.21  # above 20 Hz too (a fifth of the power)
    assert spec[2, 2] < 0.05  # white noise: a 1 Hz slice of 100 Hz holds about 1 % of it


def test_the_spectrum_of_a_flights_chunks_is_the_joined_ones_in_flat_memory():
    """What a long flight ends with: its torque in chunks as they came, never joined, one axis at a time
    (tracemalloc counts numpy's allocations: bytes, not time). Joining the chunks and converting every
    axis at once took 81 bytes a sample; this takes 37."""
    import tracemalloc

    rng = np.random.default_rng(3)
    n = 60_000
    t = np.arange(n) * DT
    x = np.column_stack([_sine(8.7, 0.2)(t), rng.standard_normal(n), _sine(25.0)(t) + 0.01 * t]).astype(np.float32)
    chunks = np.split(x, [4096, 8192, 30_001, 59_999])
    joined = metrics.spectrum(x, DT)
    tracemalloc.start()
    try:
        parts = metrics.spectrum(chunks, DT)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert np.array_equal(parts, joined, equal_nan=True)
    assert joined[0, 1] == pytest.approx(8.7, abs=1 / 600) and joined[2, 1] == pytest.approx(25.0, abs=1 / 600)
    assert peak < 45 * n, f"{peak / n:.0f} bytes a sample"


def test_saturated_fraction_after_startup_leaves_out_the_first_0p3_s():
    rec = synthetic(3.0, saturated=per_axis(lambda t: t < 0.3, lambda t: t < 0.6, lambda t: np.ones_like(t)))
    torque = metrics.run_metrics(rec)["torque"]
    assert torque["saturated_fraction_after_startup"] == pytest.approx([0.0, 0.3 / 2.7, 1.0])
    assert torque["saturated_fraction"] == pytest.approx([0.1, 0.2, 1.0])  # as before, over the whole flight


def _error(*spans_deg):
    """eta_d: an angle error of deg on roll over each (start, end, deg), zero elsewhere."""

    def eta_d(t):
        roll = np.zeros_like(t)
        for start, end, deg in spans_deg:
            roll[(t >= start - DT / 2) & (t < end - DT / 2)] = np.radians(deg)
        return np.column_stack([roll, np.zeros_like(t), np.zeros_like(t)])

    return eta_d


def lost(rec, **rule):
    from sitl_iasmc.params import LostControlParams

    return metrics.lost_control(rec, LostControlParams(**rule))


def test_an_angle_error_beyond_5_deg_for_longer_than_half_a_second_loses_control_where_it_began():
    assert lost(synthetic(4.0, eta_d=_error((2.0, 2.6, 6.0)))) == (True, pytest.approx(2.0), "angle")
    assert lost(synthetic(4.0, eta_d=_error((2.0, 2.4, 6.0)))) == (False, None, None)
    assert lost(synthetic(4.0, eta_d=_error((2.0, 2.5, 6.0)))) == (False, None, None)  # 0.5 s: not longer
    assert lost(synthetic(4.0, eta_d=_error((2.0, 2.5 + DT, 6.0)))) == (
        True,
        pytest.approx(2.0),
        "angle",
    )  # one step more
    assert lost(synthetic(4.0, eta_d=_error((2.0, 2.6, -5.0)))) == (False, None, None)  # at the bound is within it
    # two runs of 0.4 s with a step inside the bound between them are two runs
    assert lost(synthetic(4.0, eta_d=_error((2.0, 2.4, 6.0), (2.4 + DT, 2.8, 6.0)))) == (False, None, None)
    # start-up is not judged: a run from 0.2 s to 1.4 s is counted from 1 s on (0.4 s), one to 1.6 s loses
    assert lost(synthetic(4.0, eta_d=_error((0.2, 1.4, 30.0)))) == (False, None, None)
    assert lost(synthetic(4.0, eta_d=_error((0.2, 1.6, 30.0)))) == (True, pytest.approx(1.0), "angle")
    # the rule's own numbers
    assert lost(synthetic(4.0, eta_d=_error((2.0, 2.4, 6.0))), angle_window_s=0.3) == (
        True,
        pytest.approx(2.0),
        "angle",
    )
    assert lost(synthetic(4.0, eta_d=_error((2.0, 2.6, 6.0))), angle_bound_deg=7.0) == (False, None, None)
    # yaw wraps: 359 deg of yaw error is 1 deg
    wrapped = synthetic(4.0, eta_d=lambda t: np.column_stack([0 * t, 0 * t, np.full_like(t, np.radians(359.0))]))
    assert lost(wrapped) == (False, None, None)


def _saturated_share(start, end, share, axes=(0,), offset=0):
    """saturated: `share` of the steps over [start, end) on `axes` (share x 20 of every 20, from `offset`)."""

    def sat(t):
        k = np.rint(t / DT).astype(int) - offset
        on = (t >= start - DT / 2) & (t < end - DT / 2) & (k % 20 < round(share * 20))
        return np.column_stack([on if a in axes else np.zeros_like(t) for a in range(3)]).astype(float)

    return sat


def test_a_window_more_than_half_saturated_loses_control_at_the_window_start():
    assert lost(synthetic(4.0, saturated=_saturated_share(2.0, 3.0, 0.6))) == (True, pytest.approx(2.0), "saturation")
    assert lost(synthetic(4.0, saturated=_saturated_share(2.0, 3.0, 0.4))) == (False, None, None)
    assert lost(synthetic(4.0, saturated=_saturated_share(2.0, 3.0, 0.5))) == (False, None, None)  # half: not more
    # a step with any axis at its limit counts: 30 % on roll and 30 % on pitch, on other steps
    roll, pitch = _saturated_share(2.0, 3.0, 0.3), _saturated_share(2.0, 3.0, 0.3, axes=(1,), offset=6)
    assert lost(synthetic(4.0, saturated=lambda t: roll(t) + pitch(t))) == (True, pytest.approx(2.0), "saturation")
    # windows do not overlap: [1, 2) and [2, 3), each half saturated by a second straddling them
    assert lost(synthetic(4.0, saturated=_saturated_share(1.5, 2.5, 1.0))) == (False, None, None)
    # before start_s nothing is judged; the last window, incomplete at the end of the record, is not either
    assert lost(synthetic(4.0, saturated=_saturated_share(0.0, 1.0, 1.0))) == (False, None, None)
    assert lost(synthetic(3.5, saturated=_saturated_share(3.0, 3.5, 1.0))) == (False, None, None)
    assert lost(synthetic(4.0, saturated=_saturated_share(3.0, 4.0, 1.0))) == (True, pytest.approx(3.0), "saturation")
    assert lost(synthetic(4.0, saturated=_saturated_share(2.0, 3.0, 0.4)), saturated_share=0.3)[0]


def test_a_diverged_flight_lost_control_at_its_last_step_unless_the_rule_fired_before():
    quiet = synthetic(3.0)
    assert metrics.lost_control(quiet, diverged=True) == (True, pytest.approx(3.0 - DT), "diverged")
    early = synthetic(3.0, eta_d=_error((1.5, 3.0, 10.0)))
    assert metrics.lost_control(early, diverged=True) == (True, pytest.approx(1.5), "angle")
    # what a fleet vehicle's rows say after it diverged is not a flight: flown = 250 steps (to 1.25 s)
    acc = metrics.FlightMetrics(1, DT)
    acc.add({k: early.data[k][:, None] for k in ("eta_d", "eta_true", "saturated")}, early.t_s)
    assert acc.lost_control(0) == (True, pytest.approx(1.5), "angle")
    assert acc.lost_control(0, flown=250) == (True, pytest.approx(1.25 - DT), "diverged")
    assert acc.lost_control(0, flown=int(2.0 / DT)) == (
        True,
        pytest.approx(2.0 - DT),
        "diverged",
    )  # run not yet 0.5 s long
    assert acc.lost_control(0, flown=int(2.0 / DT) + 2) == (True, pytest.approx(1.5), "angle")


def test_the_same_records_chunked_in_1_7_or_all_steps_give_the_same_results():
    """Three flights at once (lost by its angle, lost by saturation, flown) fed one step at a time, 7 at a
    time and whole: loss of control and the torque numbers are the same bits, the rest within rounding."""
    recs = [
        synthetic(6.0, eta_d=_error((1.0, 1.2, 6.0), (1.3, 2.0, 6.0)), torque_cmd=per_axis(*[_sine(8.7, 0.2)] * 3)),
        synthetic(6.0, saturated=_saturated_share(3.0, 4.0, 0.55, axes=(2,)), torque_cmd=per_axis(*[_sine(2.0)] * 3)),
        synthetic(6.0, eta_d=_error((1.0, 1.5, 6.0)), saturated=_saturated_share(0.0, 6.0, 0.5)),
    ]
    data = {k: np.stack([r.data[k] for r in recs], axis=1) for k in metrics.FlightMetrics.COLUMNS}
    t = recs[0].t_s
    results = []
    for size in (1, 7, len(t)):
        acc = metrics.FlightMetrics(3, DT)
        for a in range(0, len(t), size):
            acc.add({k: v[a : a + size] for k, v in data.items()}, t[a : a + size])
        results.append([(acc.lost_control(i), acc.groups(i)) for i in range(3)])
    assert [lc for lc, _ in results[0]] == [
        (True, pytest.approx(1.3), "angle"),
        (True, pytest.approx(3.0), "saturation"),
        (False, None, None),
    ]
    exact = (
        "saturated_fraction",
        "saturated_fraction_after_startup",
        "hf_share_20hz",
        "osc_peak_hz",
        "osc_peak_share",
    )
    whole = results[-1]
    for other in results[:-1]:
        for (lc, groups), (lc0, groups0) in zip(other, whole):
            assert lc == lc0
            assert {k: groups["torque"][k] for k in exact} == {k: groups0["torque"][k] for k in exact}
            a, b = flatten(groups), flatten(groups0)  # sums in another order: the last bits may differ
            assert a.keys() == b.keys() and all(a[k] == pytest.approx(b[k], rel=1e-12) for k in a if a[k] is not None)
    one = metrics.run_metrics(recs[0])  # and one flight's record alone, as the scalar engine feeds it
    assert metrics.lost_control(recs[0]) == whole[0][0] and one["torque"] == whole[0][1]["torque"]
