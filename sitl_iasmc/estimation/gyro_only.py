"""The paper's baseline estimator: integrate the raw gyro through the Euler kinematics, no correction.

It starts from the first attitude measurement, like the EKF, and then never looks at one again, so
its error grows with the gyro bias and drift.
"""

from __future__ import annotations

from sitl_iasmc.frames import Vec3, euler_rates, wrap_pi
from sitl_iasmc.laws import law


class GyroIntegrator:
    def __init__(self) -> None:
        self.euler: Vec3 = (0.0, 0.0, 0.0)
        self.initialised = False

    def reset(self, euler: Vec3) -> None:
        self.euler = euler
        self.initialised = True

    def predict(self, gyro: Vec3, dt: float) -> None:
        self.euler = gyro_integration(self.euler, gyro, dt)


@law
def gyro_integration(euler: Vec3, gyro: Vec3, dt: float) -> Vec3:
    """One explicit Euler step of the ZYX kinematics with the raw gyro."""
    phi, theta, psi = euler
    d = euler_rates(phi, theta, gyro[0], gyro[1], gyro[2])
    return (phi + dt * d[0], theta + dt * d[1], wrap_pi(psi + dt * d[2]))
