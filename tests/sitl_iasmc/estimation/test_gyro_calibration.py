"""ekf.gyro_calibration_s: the bias prior of a gyro calibrated at rest before the flight (ours; 0 = the
paper's prior, unchanged)."""

import math

import numpy as np
import pytest

from sitl_iasmc.control.pipeline import FlightController
from sitl_iasmc.estimation.ekf import AttitudeEKF, bias_prior_variance
from sitl_iasmc.metrics import wrap
from sitl_iasmc.params import ParamError, load_params


def test_off_it_is_the_papers_prior():
    p = load_params("paper-attitude")
    assert p.ekf.gyro_calibration_s == 0.0
    assert bias_prior_variance(p.ekf, p.sensors, 0.005) == (0.02**2, 0.02**2, 0.02**2)
    assert bias_prior_variance(p.ekf, p.sensors, None) == (0.02**2,) * 3  # no IMU rate needed


def test_on_it_is_the_gyro_noise_over_the_samples_averaged_and_the_residual_a_calibration_leaves():
    p = load_params("paper-attitude", overrides=["ekf.gyro_calibration_s=2"])
    var = bias_prior_variance(p.ekf, p.sensors, 0.005)  # 400 samples, and 0.001 rad/s of residual (1 sigma)
    r2 = 0.001**2
    assert var == pytest.approx((0.001**2 / 400 + r2, 0.001**2 / 400 + r2, 0.002**2 / 400 + r2), rel=1e-12)
    exact = load_params(
        "paper-attitude", overrides=["ekf.gyro_calibration_s=2", "ekf.gyro_calibration_residual_rad_s=0"]
    )
    assert bias_prior_variance(exact.ekf, exact.sensors, 0.005) == pytest.approx(
        (0.001**2 / 400, 0.001**2 / 400, 0.002**2 / 400), rel=1e-12
    )
    ekf = FlightController(p, "esmc").estimator
    ekf.update((0.01, 0.02, 0.03))  # the first measurement starts the filter
    assert np.diag(ekf.kf.P)[3:] == pytest.approx(var, rel=1e-12)
    with pytest.raises(ValueError, match="needs the IMU sample period"):
        AttitudeEKF(p.ekf, p.sensors)


def test_a_negative_calibration_time_is_refused():
    with pytest.raises(ParamError, match=r"ekf.gyro_calibration_s .*must be >= 0"):
        load_params("paper-attitude", overrides=["ekf.gyro_calibration_s=-1"])


def test_a_calibrated_gyro_lowers_the_ekf_error_of_the_paper_flight():
    """The paper's gyro has no bias; its EKF's 0.02 rad/s prior makes it learn one from the noisy attitude
    measurements, which dominates its error over the flight. Calibrated, the prior is 20x tighter (the
    residual a calibration leaves, 0.001 rad/s; measured: 0.64x 0.79x 0.53x the error). The mean over 10
    seeds (a single seed's attitude noise can hide it), in the fleet engine."""
    fleet = pytest.importorskip("sitl_iasmc.fleet")
    seeds = range(1, 11)

    def mean_rmse_after_2s(overrides):
        params = load_params("paper-attitude", overrides=["scenario.duration_s=8", *overrides])
        results = fleet.fly([fleet.Flight(params, "esmc", s) for s in seeds], records=list(range(len(seeds))))
        out = []
        for r in results:
            late = r.record.t_s >= 2.0
            err = np.degrees(wrap(r.record.data["eta_ekf"][late] - r.record.data["eta_true"][late]))
            out.append(np.sqrt(np.mean(err**2, axis=0)))
        return np.mean(out, axis=0)

    paper, calibrated = mean_rmse_after_2s([]), mean_rmse_after_2s(["ekf.gyro_calibration_s=1"])
    print(f"measured: EKF RMSE after 2 s, seeds 1-10: paper {np.round(paper, 3)}, calibrated {np.round(calibrated, 3)}")
    assert np.all(calibrated < 0.85 * paper) and math.isfinite(calibrated.sum())


def test_with_the_residual_prior_the_filter_still_learns_a_bias_the_calibration_left():
    """The option must not take the calibration as exact: a 0.002 rad/s bias left over is learned (the EKF's
    bias estimate at the end within 30 % of it), where an exact prior (residual 0) leaves most of it."""
    fleet = pytest.importorskip("sitl_iasmc.fleet")
    seeds = range(1, 6)

    def final_bias(overrides):
        sets = ["scenario.duration_s=8", "ekf.gyro_calibration_s=1", "truth.sensors.gyro_bias_rad_s=0.002", *overrides]
        params = load_params("paper-attitude", overrides=sets)
        results = fleet.fly([fleet.Flight(params, "iasmc", s) for s in seeds], records=list(range(len(seeds))))
        return np.mean([r.record.data["bias_ekf"][-1] for r in results], axis=0)

    kept, exact = final_bias([]), final_bias(["ekf.gyro_calibration_residual_rad_s=0"])
    print(f"measured: EKF bias after 8 s of a 0.002 rad/s residual: residual prior {kept}, exact prior {exact}")
    assert np.all(np.abs(kept - 0.002) < 0.3 * 0.002)
    assert np.all(np.abs(exact - 0.002) > np.abs(kept - 0.002))
