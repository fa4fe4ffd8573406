"""The paper's scenarios in-process, and what the open choices (docs/architecture.md, section 5) do."""

import json

import numpy as np
import pytest

from sitl_iasmc.metrics import document, run_metrics, without_timing
from sitl_iasmc.params import load_params
from sitl_iasmc.sim import simulate
from tests.flights import flown


def fly(controller="iasmc", scenario="paper-attitude", overrides=(), seed=1):
    """A flight and its metrics; the flight is flown once per pytest run (tests/flights.py)."""
    record, wall = flown(controller, seed, scenario, tuple(overrides))
    return record, run_metrics(record, wall)


def fly_again(controller="iasmc", seed=1):
    """A fresh flight, not the shared one: for what flying again must give."""
    record, wall = simulate(load_params("paper-attitude", seed=seed), controller)
    return record, run_metrics(record, wall)


@pytest.fixture(scope="module")
def paper_runs():
    return {c: fly(c) for c in ("iasmc", "smc", "pid")}


def test_iasmc_tracks_the_paper_attitude_within_half_a_degree(paper_runs):
    rec, m = paper_runs["iasmc"]
    assert len(rec.t_s) == 2400
    assert all(v < 0.5 for v in m["angles"]["rmse_after_2s_deg"]), m["angles"]
    k = rec.gain
    assert np.isfinite(k).all()
    assert (k >= 0).all() and (k <= np.array(load_params().iasmc.k_max)).all()
    assert np.isfinite(rec.torque_cmd).all() and np.isfinite(rec.eta_true).all()


def test_sign_smc_chatters_at_least_three_times_more(paper_runs):
    ias = np.array(paper_runs["iasmc"][1]["torque"]["tv_nm_s"])
    smc = np.array(paper_runs["smc"][1]["torque"]["tv_nm_s"])
    assert np.all(smc >= 3 * ias), (smc, ias)
    # and the chattering is high-frequency
    assert np.all(
        np.array(paper_runs["smc"][1]["torque"]["hf_share_20hz"])
        > np.array(paper_runs["iasmc"][1]["torque"]["hf_share_20hz"])
    )


def test_pid_baseline_flies(paper_runs):
    assert all(v < 1.0 for v in paper_runs["pid"][1]["angles"]["rmse_after_2s_deg"])


def test_controllers_see_identical_noise(paper_runs):
    """The attitude measurement noise and gyro stream are the same realisation for every controller:
    the gyro-only estimate differs only through the flight, but the EKF's *error statistics* are near."""
    recs = [paper_runs[c][0] for c in ("iasmc", "smc", "pid")]
    # gyro noise realisation: measured - true - bias, identical to float32 rounding of the sum
    noise = [r.rate_meas - r.rate_true - r.bias_true for r in recs]
    for n in noise[1:]:
        np.testing.assert_allclose(n, noise[0], atol=2e-6)  # float32 rounding of rates up to ~10 rad/s


def test_same_seed_same_metrics_bit_for_bit(paper_runs):
    _, again = fly_again("iasmc")  # flown anew, not the shared flight
    first = json.dumps(without_timing(document([paper_runs["iasmc"][1]])), sort_keys=True)
    assert json.dumps(without_timing(document([again])), sort_keys=True) == first
    _, other = fly("iasmc", seed=2)
    assert json.dumps(without_timing(document([other])), sort_keys=True) != first


def test_ekf_beats_gyro_only_tenfold_on_paper_ekf():
    _, m = fly(scenario="paper-ekf")
    ekf, gyro = np.array(m["ekf"]["rmse_deg"]), np.array(m["gyro_only"]["rmse_deg"])
    assert np.all(ekf * 10 <= gyro), (ekf, gyro)
    assert m["duration_s"] == 60.0


# --- the open choices of the paper, each shown by what the other option does -----------------------

SHORT = ("scenario.duration_s=6",)


def test_k_in_newton_metres_chatters_between_the_limits():
    """k taken literally in N m: h k / (phi J) ~ 4 > 2 at 200 Hz, so the boundary layer is unstable."""
    _, good = fly(overrides=SHORT)
    _, bad = fly(overrides=SHORT + ("iasmc.k_unit=nm",))
    tv_good, tv_bad = np.array(good["torque"]["tv_nm_s"]), np.array(bad["torque"]["tv_nm_s"])
    assert np.all(tv_bad > 10 * tv_good), (tv_bad, tv_good)
    assert max(bad["torque"]["saturated_fraction"]) > 0.2
    assert max(good["torque"]["saturated_fraction"]) < 0.01


def test_integral_surface_rejects_a_steady_disturbance():
    """A constant disturbance torque (a Gauss-Markov process with a correlation time of 10^6 s):
    the integral surface drives the mean rate error to zero; s = e leaves tau_dist / (J lambda)."""
    const = SHORT + ("disturbance.correlation_time_s=1e6", "disturbance.sigma_nm=0.02")
    rec_i, m_i = fly(overrides=const)
    rec_p, m_p = fly(overrides=const + ("iasmc.surface=proportional",))
    late = rec_i.t_s > 3
    err_i = np.abs(np.mean((rec_i.rate_d - rec_i.rate_true)[late], axis=0))
    err_p = np.abs(np.mean((rec_p.rate_d - rec_p.rate_true)[late], axis=0))
    assert np.all(err_i < 0.2 * err_p), (err_i, err_p)
    assert np.mean(m_i["angles"]["rmse_after_2s_deg"]) < np.mean(m_p["angles"]["rmse_after_2s_deg"])


def test_numeric_rate_setpoint_derivative_makes_yaw_chatter():
    _, analytic = fly(overrides=SHORT)
    _, numeric = fly(overrides=SHORT + ("iasmc.rate_sp_dot=numeric",))
    yaw_a, yaw_n = analytic["torque"]["tv_nm_s"][2], numeric["torque"]["tv_nm_s"][2]
    assert yaw_n > 3 * yaw_a, (yaw_n, yaw_a)


def test_truth_feedback_tracks_better_than_the_ekf():
    _, truth = fly(overrides=SHORT + ("scenario.attitude_feedback=truth",))
    _, ekf = fly(overrides=SHORT)
    assert np.mean(truth["angles"]["rmse_after_2s_deg"]) < np.mean(ekf["angles"]["rmse_after_2s_deg"])


def test_without_the_reference_feedforward_the_sinusoids_are_not_tracked_within_half_a_degree():
    _, ff = fly()
    _, no_ff = fly(overrides=("outer_loop.feedforward=false",))
    assert max(ff["angles"]["rmse_after_2s_deg"]) < 0.5 < max(no_ff["angles"]["rmse_after_2s_deg"])


def test_a_yaw_step_beyond_the_rotors_authority_keeps_roll_pitch_and_collective():
    """A 40 deg yaw step at t = 0 asks for far more than the 0.19 N m of yaw the rotors have at hover:
    the mixer gives up yaw, keeps collective thrust (so the vehicle does not climb) and roll and pitch
    track their sinusoids as well as without the step; the IASMC's yaw gain stays within k_max."""
    common = (
        "scenario.duration_s=4",
        "reference.freq_rad_s=[0.6,0.8,0]",
        "reference.phase_rad=[0,0.25,1.5707963267948966]",
    )
    rec, m = fly("iasmc", overrides=(*common, "reference.amplitude_deg=[12,10,40]"))
    calm, calm_m = fly("iasmc", overrides=(*common, "reference.amplitude_deg=[12,10,0]"))
    tilt = np.cos(rec.eta_true[:, 0]) * np.cos(rec.eta_true[:, 1])
    early = rec.t_s < 1.0
    assert rec.torque_applied[early, 2].max() > 0.17  # yaw ran at its authority ...
    assert rec.torque_applied[:, 2].max() < 0.19  # ... and never beyond
    vertical = rec.thrust_applied * tilt
    assert np.abs(vertical[early] - 9.81).max() < 0.02 * 9.81, "collective thrust was not kept"
    assert abs(rec.eta_true[-1, 2] - np.radians(40)) < np.radians(1.0)  # yaw got there
    slew = early & (rec.t_s > 0.3)  # after the roll/pitch start-up transient both flights share
    err = np.degrees(np.abs(rec.eta_d[slew, :2] - rec.eta_true[slew, :2])).max(axis=0)
    calm_err = np.degrees(np.abs(calm.eta_d[slew, :2] - calm.eta_true[slew, :2])).max(axis=0)
    assert np.all(err < calm_err + 0.5), (err, calm_err)  # roll and pitch tracked during the yaw slew
    late, calm_late = m["angles"]["rmse_after_2s_deg"][:2], calm_m["angles"]["rmse_after_2s_deg"][:2]
    assert np.all(np.asarray(late) < 1.5 * np.asarray(calm_late) + 0.05), (late, calm_late)
    assert rec.gain[:, 2].max() <= load_params().iasmc.k_max[2]


def test_the_tuned_gains_lose_control_at_20_ms_motor_lag_and_sim_says_so(tmp_path, capsys):
    """paper-attitude-tuned's IASMC gains, tuned at no motor lag, limit-cycle at 20 ms (about 10 deg RMS with
    the torque at its limit most of the time): `sim` reports flight.lost_control and says so under its
    table; the nominal flight of the same seed keeps control."""
    from sitl_iasmc.cli import main
    from sitl_iasmc.sim import flight_group

    out = tmp_path / "lag"
    argv = ["sim", "--scenario", "paper-attitude-tuned", "--controller", "iasmc", "--seed", "7001"]
    argv += ["--set", "rotor.motor_time_constant_s=0.02", "--engine", "scalar", "--no-figures", "--out", str(out)]
    assert main(argv) == 0
    lag = json.loads((out / "metrics.json").read_text())["runs"][0]
    assert lag["flight"]["lost_control"] is True and lag["flight"]["diverged"] is False
    assert 1.0 <= lag["flight"]["lost_control_at_s"] < 3.0
    assert "IASMC: lost control in 1 of 1 flights (0 diverged), at " in capsys.readouterr().out
    record, _ = flown("iasmc", 7001, "paper-attitude-tuned")
    nominal = {
        **run_metrics(record),
        "flight": flight_group(record, 2400, load_params("paper-attitude-tuned").lost_control),
    }
    assert nominal["flight"]["lost_control"] is False and nominal["flight"]["lost_control_at_s"] is None
    sat_lag, sat_nominal = (
        lag["torque"]["saturated_fraction_after_startup"],
        nominal["torque"]["saturated_fraction_after_startup"],
    )
    assert max(sat_lag) > 0.5 > 0.05 > max(sat_nominal)
    for name, m in (("20 ms lag", lag), ("nominal", nominal)):
        t = m["torque"]
        print(
            f"measured: paper-attitude-tuned IASMC seed 7001, {name}: lost_control {m['flight']['lost_control']}"
            f" at {m['flight']['lost_control_at_s']} s; saturated after 0.3 s {np.round(t['saturated_fraction_after_startup'], 3)};"
            f" osc peak {np.round(t['osc_peak_hz'], 2)} Hz, share at the peak {np.round(t['osc_peak_share'], 3)}"
        )
