"""Per-flight claim verdicts (the thresholds of claims.check) and the summary statistics."""

import math

import numpy as np
import pytest
from scipy import stats as sps

from sitl_iasmc import claims
from sitl_iasmc.sweep import stats, verdicts
from sitl_iasmc.sweep.task import flatten

CLAIM_OF = {  # claims.check's row titles -> the per-flight claim names
    "angle errors within +-0.5 deg after the transient": "settle",
    "angle RMS error": "angle_rms",
    "body-rate RMS error": "rate_rms",
    "sliding-surface norm ||s|| falls to ~0": "sliding",
    "control effort after convergence": "effort",
    "adaptive gains k_i bounded": "gains",
    "IASMC chatters less than classical SMC": "chatter",
}


def run(controller, settle, rms, rate, peak, late, effort, kseen, tv):
    return {
        "controller": controller,
        "seed": 1,
        "duration_s": 12.0,
        "ekf": {"rmse_deg": [0.1] * 3},
        "gyro_only": {"rmse_deg": [1.0] * 3},
        "angles": {
            "rmse_deg": [0.5] * 3,
            "rmse_after_2s_deg": rms,
            "max_abs_after_2s_deg": [1.0] * 3,
            "settle_0p5deg_s": settle,
        },
        "rates": {"rmse_deg_s": rate, "rmse_after_2s_deg_s": [1.0] * 3},
        "torque": {
            "tv_nm_s": tv,
            "hf_share_20hz": [0.1] * 3,
            "effort_mean_after_3s_nm": effort,
            "saturated_fraction": [0] * 3,
        },
        "sliding": {"norm_peak": peak, "norm_mean_after_3s": late},
        "gains": {"k_final": kseen, "k_max_seen": kseen},
        "flight": {"completed": True, "steps": 10, "failsafe_steps": 0, "diverged": False},
    }


CASES = [  # settle, rms, rate, peak, late, effort, k_max_seen, IASMC tv, SMC tv
    ([1.0, 1.5, 0.2], [0.3, 0.99, 0.2], [10.0, 12, 15.0], 3.6, 0.35, 0.0199, [2.0, 2.0, 3.0], [0.2] * 3, [0.6] * 3),
    ([1.0, None, 0.2], [0.3, 1.0, 0.2], [9.99, 12, 15], 2.4, 0.1, 0.02, [2.0, 2.1, 3.0], [0.2] * 3, [0.59, 1, 1]),
    ([1.51, 1.0, 0.2], [0.3, 0.3, 0.2], [10, 12, 15.01], 5.0, 0.49, 0.01, [2.0, 2.0, 3.0], [0.2] * 3, [0.6] * 3),
    ([0.0, 0.0, 0.0], [1.2, 0.3, 0.2], [11, 11, 11], 3.0, 0.31, 0.03, [1.0, 1.0, 1.0], [0.0, 0.2, 0.2], [0.1, 1, 1]),
]


@pytest.mark.parametrize("case", CASES)
def test_per_flight_verdicts_are_claims_check_on_that_one_flight(paper, case):
    settle, rms, rate, peak, late, effort, kseen, tv_i, tv_s = case
    ias = run("iasmc", settle, rms, rate, peak, late, effort, kseen, tv_i)
    smc = run("smc", settle, rms, rate, peak, late, effort, kseen, tv_s)
    # (the EKF row is the EKF study's, not judged on paper-attitude's unbiased gyro: n/a there)
    checked = [c for c in claims.check([ias, smc], paper) if c.verdict != "n/a"]
    expected = {CLAIM_OF[c.claim]: c.verdict == "reproduced" for c in checked}
    got = verdicts.judge(flatten(ias), "iasmc", paper.iasmc.k_max)
    got["chatter"] = verdicts.chatter(flatten(ias), flatten(smc))
    assert got == expected


def test_the_gain_bound_applies_to_the_iasmc_only_and_a_diverged_flight_holds_nothing(paper):
    row = flatten(run("smc", *CASES[0][:7], [0.1] * 3))
    assert verdicts.judge(row, "smc", paper.iasmc.k_max)["gains"] is None
    diverged = {"flight.diverged": True, "flight.completed": False}
    assert set(verdicts.judge(diverged, "iasmc", paper.iasmc.k_max).values()) == {False}
    assert verdicts.chatter(row, None) is None
    assert verdicts.chatter(diverged, row) is False


def test_a_flight_that_lost_control_holds_no_claim_however_good_its_numbers(paper):
    settle, rms, rate, peak, late, effort, kseen, tv_i, _ = CASES[0]
    ias = run("iasmc", settle, rms, rate, peak, late, effort, kseen, tv_i)
    smc = flatten(run("smc", settle, rms, rate, peak, late, effort, kseen, [1.0] * 3))
    kept = flatten(ias)
    assert all(verdicts.judge(kept, "iasmc", paper.iasmc.k_max).values()) and verdicts.chatter(kept, smc)
    lost = flatten({**ias, "flight": {**ias["flight"], "lost_control": True, "lost_control_at_s": 1.0}})
    assert set(verdicts.judge(lost, "iasmc", paper.iasmc.k_max).values()) == {False}
    assert (
        verdicts.chatter(lost, smc) is False and verdicts.chatter(kept, {**smc, "flight.lost_control": True}) is False
    )
    # the sweep's claim columns carry it
    assert "flight.lost_control" in stats._claim_columns(list(lost))


def test_wilson_interval_and_the_t_interval_of_the_mean():
    share, lo, hi = stats.wilson(0, 1000)
    assert share == 0 and lo == 0 and hi == pytest.approx(0.00383, abs=1e-5)  # known value
    share, lo, hi = stats.wilson(500, 1000)
    assert (lo, hi) == pytest.approx((0.46907, 0.53093), abs=1e-5)
    x = np.random.default_rng(3).normal(2.0, 0.5, 40)
    mean, std, lo, hi = stats.mean_interval(x)
    ref = sps.t.interval(0.95, len(x) - 1, loc=x.mean(), scale=sps.sem(x))
    assert mean == pytest.approx(x.mean()) and std == pytest.approx(x.std(ddof=1))
    assert (lo, hi) == pytest.approx(ref)
    assert math.isnan(stats.mean_interval(x[:1])[2])


def test_the_sweep_table_counts_the_flights_that_lost_control_beside_the_diverged():
    from rich.console import Console

    from sitl_iasmc.sweep import report
    from sitl_iasmc.sweep import spec as S

    spec = S.resolve("paper-attitude", None, ["scenario.duration_s=2"], [], ("iasmc",), None, 5)
    summaries = [
        stats.Summary(0, "iasmc", "flight.diverged", 5, 0.2, math.nan, 0, 1, math.nan, None),
        stats.Summary(0, "iasmc", "flight.lost_control", 5, 0.6, math.nan, 0, 1, math.nan, None),
    ]
    console = Console(width=200, record=True)
    for t in report.group_tables(spec, summaries):
        console.print(t)
    assert "IASMC, 5 flights (3 lost control, 1 diverged)" in console.export_text()
