"""The attitude EKF of the paper (docs/architecture.md, section 5) on filterpy's ExtendedKalmanFilter.

filterpy's pitfalls, handled here: its `predict()` is linear, so `predict_x` is overridden with the
nonlinear kinematics and `F` is set to their Jacobian before each prediction; `update()` wants z as a
column and `Hx` to return one; its default residual does not wrap angles, so yaw's is wrapped. The
covariance update is filterpy's Joseph form.

Deviation from the paper (which does not say): the gyro sample taken at t(k) is applied over the interval
[t(k-1), t(k)] that ends at it (a backward step: the prediction to t(k) uses the rate measured at t(k)),
because that is the sample the controller holds when it must answer t(k); there is no later one to wait for.

Resolved open choice (initial state): the filter starts from the first attitude measurement with that
measurement's covariance and zero bias with `initial_bias_sigma_rad_s`; with no measurement yet, from
level with `initial_angle_sigma_deg`.

Estimator option (ours, `ekf.gyro_calibration_s` > 0): the gyro was calibrated at rest before the flight,
averaging T / dt_imu samples, as PX4 and ArduPilot do at boot. The calibration leaves a bias error of the
gyro noise over the root of the samples averaged, and what the bias drifts between calibration and flight
(`gyro_calibration_residual_rad_s`, 0.001 rad/s): their root sum of squares is the bias prior, per axis, in
place of `initial_bias_sigma_rad_s` (0.02 rad/s, an uncalibrated gyro), so the filter keeps estimating the
residual bias. The vehicle's `sensors.gyro_bias_rad_s`
is then the bias the calibration left (the paper's gyro has none). The rest phase itself is not flown (it
would be the vehicle's: samples at rest before t = 0); the EKF takes from it its bias prior only, not the
attitude it would also have averaged.
"""

from __future__ import annotations

import math

import numpy as np

from sitl_iasmc.estimation import model
from sitl_iasmc.estimation.filterpy_import import extended_kalman_filter
from sitl_iasmc.frames import Vec3, wrap_pi
from sitl_iasmc.params import EkfParams, SensorParams

ExtendedKalmanFilter = extended_kalman_filter()  # filterpy's, without the second scipy.stats takes


class _EulerEKF(ExtendedKalmanFilter):
    x_predicted: np.ndarray | None = None

    def predict_x(self, u=0):  # noqa: ARG002 - the nonlinear prediction is computed with F and Q
        self.x = self.x_predicted


def bias_prior_variance(ekf: EkfParams, sensors: SensorParams, imu_dt_s: float | None) -> Vec3:
    """The initial bias variance per axis: the paper's prior, or what a pre-flight calibration leaves."""
    if ekf.gyro_calibration_s <= 0.0:
        v = ekf.initial_bias_sigma_rad_s**2
        return (v, v, v)
    if imu_dt_s is None or imu_dt_s <= 0.0:
        raise ValueError("ekf.gyro_calibration_s needs the IMU sample period (imu_dt_s)")
    samples = max(1.0, ekf.gyro_calibration_s / imu_dt_s)
    g, r = sensors.gyro_noise_rad_s, ekf.gyro_calibration_residual_rad_s
    return (g[0] * g[0] / samples + r * r, g[1] * g[1] / samples + r * r, g[2] * g[2] / samples + r * r)


class AttitudeEKF:
    def __init__(self, ekf: EkfParams, sensors: SensorParams, imu_dt_s: float | None = None):
        self.params = ekf
        self.gyro_sigma = sensors.gyro_noise_rad_s
        self.bias_walk = ekf.bias_walk_rad_s_sqrt_s
        self.bias_var0 = bias_prior_variance(ekf, sensors, imu_dt_s)
        self.R = np.diag(np.square(np.radians(sensors.attitude_noise_deg)))
        self.kf = _EulerEKF(dim_x=6, dim_z=3)
        self.kf.R = self.R.copy()
        self.initialised = False
        self.reset()

    def reset(self, euler: Vec3 | None = None) -> None:
        kf, p = self.kf, self.params
        angle_var = np.square(np.radians([p.initial_angle_sigma_deg] * 3))
        x0 = (0.0, 0.0, 0.0)
        if euler is not None:
            x0, angle_var = euler, np.diag(self.R)
        kf.x = np.array([[x0[0]], [x0[1]], [x0[2]], [0.0], [0.0], [0.0]])
        kf.P = np.diag(np.concatenate([angle_var, self.bias_var0]))
        self.initialised = euler is not None

    def predict(self, gyro: Vec3, dt: float) -> None:
        kf = self.kf
        kf.x_predicted, kf.F, kf.Q = model.predict_terms(kf.x, gyro, dt, self.gyro_sigma, self.bias_walk)
        kf.predict()

    def update(self, euler: Vec3) -> None:
        if not self.initialised:
            self.reset(euler)
            return
        kf = self.kf
        kf.update(np.array([[euler[0]], [euler[1]], [euler[2]]]), model.H_jacobian, model.h, residual=model.residual)
        kf.x[2, 0] = wrap_pi(float(kf.x[2, 0]))

    @property
    def euler(self) -> Vec3:
        x = self.kf.x
        return (float(x[0, 0]), float(x[1, 0]), float(x[2, 0]))

    @property
    def bias(self) -> Vec3:
        x = self.kf.x
        return (float(x[3, 0]), float(x[4, 0]), float(x[5, 0]))

    @property
    def angle_sigma_deg(self) -> Vec3:
        return tuple(math.degrees(math.sqrt(self.kf.P[i, i])) for i in range(3))  # type: ignore[return-value]
