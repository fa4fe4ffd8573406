"""The paper's claims against flown runs on several seeds, their computed reasons, and the tables."""

import copy
import io
import re

import numpy as np
import pytest
from rich.console import Console

from sitl_iasmc import claims
from sitl_iasmc.metrics import run_metrics
from sitl_iasmc.params import load_params
from sitl_iasmc.tables import claims_table, results_table
from tests.flights import flown

SEEDS = (1, 2, 3, 4)


def fly(controller, seed, scenario="paper-attitude", overrides=()):
    """A flight's metrics; the flight is flown once per pytest run (tests/flights.py)."""
    return run_metrics(flown(controller, seed, scenario, tuple(overrides))[0])


@pytest.fixture(scope="module")
def runs():
    """IASMC and SMC on the paper's scenario, seeds 1-4 (about 3 s)."""
    return [fly(c, s) for s in SEEDS for c in ("iasmc", "smc")]


def by(runs, controller):
    return {r["seed"]: r for r in runs if r["controller"] == controller}


def claim(rows, start):
    return next(r for r in rows if r.claim.startswith(start))


def test_sign_smc_chatters_three_times_more_on_every_seed(runs, paper):
    ias, smc = by(runs, "iasmc"), by(runs, "smc")
    for seed in SEEDS:
        tv_i, tv_s = np.array(ias[seed]["torque"]["tv_nm_s"]), np.array(smc[seed]["torque"]["tv_nm_s"])
        assert np.all(tv_s >= 3 * tv_i), (seed, tv_s, tv_i)
        hf_i, hf_s = ias[seed]["torque"]["hf_share_20hz"], smc[seed]["torque"]["hf_share_20hz"]
        assert np.all(np.array(hf_s) > np.array(hf_i)), (seed, hf_s, hf_i)  # and it is high-frequency
    row = claim(claims.check(runs, paper), "IASMC chatters less")
    assert row.verdict == "reproduced" and "lowest seed" in row.measured and "(of 4 seeds)" in row.measured


def test_the_ekf_beats_gyro_only_on_every_seed(runs, paper):
    # in the paper's EKF study (bias and its random walk) tenfold on every axis, on every seed
    ekf_study = []
    for seed in SEEDS:
        m = fly("iasmc", seed, "paper-ekf", ["scenario.duration_s=30"])
        ekf, gyro = np.array(m["ekf"]["rmse_deg"]), np.array(m["gyro_only"]["rmse_deg"])
        assert np.all(ekf * 10 <= gyro), (seed, ekf, gyro)
        ekf_study.append(m)
    ekf_params = load_params("paper-ekf", overrides=["scenario.duration_s=30"])
    assert claim(claims.check(ekf_study, ekf_params), "the EKF estimates").verdict == "reproduced"
    # on the attitude study, where the gyro has no bias, better on these seeds and axes; but the claim is
    # the EKF study's (a gyro without bias or drift can beat the EKF on some seeds): not judged there
    for r in by(runs, "iasmc").values():
        assert np.all(np.array(r["ekf"]["rmse_deg"]) < np.array(r["gyro_only"]["rmse_deg"])), r["seed"]
    row = claim(claims.check(runs, paper), "the EKF estimates")
    assert row.verdict == "n/a" and "paper-ekf" in row.why


@pytest.mark.filterwarnings("error")
def test_a_seed_that_never_settles_is_counted_as_never_without_a_warning(runs, paper):
    ias = [r for r in runs if r["controller"] == "iasmc"]
    never = copy.deepcopy(ias)
    never[1]["angles"]["settle_0p5deg_s"] = [None, 1.0, 1.2]
    for r in never[2:]:
        r["angles"]["settle_0p5deg_s"] = [None, None, 1.0]
    row = claim(claims.check(never, paper), "angle errors within")
    # roll: 3 of 4 seeds never settle, pitch 2 of 4, yaw every seed settles
    assert re.search(r"t = \[[\d.]+ \(3 of 4 seeds never\), [\d.]+ \(2 of 4 seeds never\), [\d.]+\]", row.measured)
    assert row.verdict == "contradicted"
    for r in never:
        r["angles"]["settle_0p5deg_s"] = [None, None, None]
    assert "t = [never, never, never]" in claim(claims.check(never, paper), "angle errors").measured
    settled = copy.deepcopy(ias)
    for r in settled:
        r["angles"]["settle_0p5deg_s"] = [1.0, 1.2, 1.4]
        r["angles"]["max_abs_after_2s_deg"] = [0.3, 0.3, 0.3]
    row = claim(claims.check(settled, paper), "angle errors within")
    assert row.verdict == "reproduced" and row.why == "" and "[1.00, 1.20, 1.40]" in row.measured


def test_the_reasons_are_computed_from_the_runs(runs, paper):
    ias = [r for r in runs if r["controller"] == "iasmc"]
    why = claim(claims.check(ias, paper), "angle errors within").why
    # these flights: k adapts to below k_max, and the reason says by how much
    assert "k_max does not bind" in why
    peak = np.mean([r["gains"]["k_max_seen"] for r in ias], axis=0) / np.array(paper.iasmc.k_max)
    assert f"k peaks at [{', '.join(f'{100 * x:.0f}' for x in peak)}] %" in why
    # a run whose k sits at k_max on roll, and whose EKF error is a tenth: another reason
    other = copy.deepcopy(ias)
    for r in other[:3]:
        r["gains"]["k_max_seen"][0] = paper.iasmc.k_max[0]
    for r in other:
        r["ekf"]["rmse_deg"] = [x / 10 for x in r["ekf"]["rmse_deg"]]
    why_other = claim(claims.check(other, paper), "angle errors within").why
    assert "k_max binds: k reaches it (roll in 3 of 4 seeds)" in why_other
    share = np.mean([r["ekf"]["rmse_deg"] for r in ias], axis=0) / np.mean(
        [r["angles"]["rmse_after_2s_deg"] for r in ias], axis=0
    )
    assert f"is [{', '.join(f'{100 * x:.0f}' for x in share)}] % of the tracking error" in why
    assert f"is [{', '.join(f'{10 * x:.0f}' for x in share)}] % of the tracking error" in why_other
    # the same flights under other parameters: truth fed back, no disturbance
    p = load_params("paper-attitude", overrides=["scenario.attitude_feedback=truth", "disturbance.model=none"])
    why_truth = claim(claims.check(ias, p), "angle errors within").why
    assert "no disturbance acts" in why_truth and "no estimator error in the loop" in why_truth
    effort = claim(claims.check(ias, p), "control effort")
    assert "no disturbance acts" in effort.why and "RMS norm" in claim(claims.check(ias, paper), "control effort").why
    # the rate claim's reason is the measured share of the first 2 s, not a fixed sentence
    rate = claim(claims.check(ias, paper), "body-rate RMS")
    short = copy.deepcopy(ias)
    for r in short:
        r["rates"]["rmse_after_2s_deg_s"] = [x / 3 for x in r["rates"]["rmse_after_2s_deg_s"]]
    assert rate.why != claim(claims.check(short, paper), "body-rate RMS").why


def test_claims_take_hundreds_of_runs_and_agree_with_their_mean(runs, paper):
    few = claims.check(runs, paper)
    many = claims.check([copy.deepcopy(r) for _ in range(100) for r in runs], paper)
    assert [r.verdict for r in many] == [r.verdict for r in few]
    for a, b in zip(few, many):
        assert a.measured.replace("1 of 4 seeds", "1 in 4").replace("4 seeds", "N") == b.measured.replace(
            "100 of 400 seeds", "1 in 4"
        ).replace("400 seeds", "N"), a.claim
    assert claims.check([r for r in runs if r["controller"] == "smc"], paper) == []


def _text(table, width=200) -> str:
    console = Console(width=width, record=True, file=io.StringIO())
    console.print(table)
    return console.export_text()


def test_tables_keep_the_units_and_brackets_rich_would_read_as_markup(runs, paper):
    text = _text(results_table(runs, "paper-attitude"))
    for label in ("[deg]", "[s]", "[rad/s]", "[deg/s]", "[N m/s]", "within 0.5 deg from [s], - never"):
        assert label in text, label
    assert "IASMC" in text and "SMC" in text and "mean of 4 seeds" in text
    never = [copy.deepcopy(r) for r in runs]
    never[0]["angles"]["settle_0p5deg_s"] = [None, None, None]
    text = _text(claims_table(claims.check(never, paper)), width=400)
    assert "stays within from t = [" in text and "seeds never)" in text
    assert "reproduced" in text and "contradicted" in text


def test_the_results_table_says_what_s_is_for_a_pid():
    runs = [fly("iasmc", 1), fly("pid", 1)]
    text = _text(results_table(runs, "paper-attitude"), width=400)
    assert "||s|| rows: PID: the rate error w_d - w (rad/s): a PID has no sliding surface" in text
    assert "IASMC:" not in text  # the paper's own surface needs no note
    assert "||s||" in _text(results_table([fly("iasmc", 1)], "paper-attitude")) and "||s|| rows" not in _text(
        results_table([fly("iasmc", 1)], "paper-attitude")
    )
