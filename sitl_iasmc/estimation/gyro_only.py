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


# --- the same integrator as a feedback estimator (`--estimator gyro`): the paper's baseline, no bias ----

EULER, INIT = 0, 3


def _constants(params) -> list[float]:  # noqa: ARG001
    return []


def _initial(params) -> list[float]:  # noqa: ARG001
    return [0.0, 0.0, 0.0, 0.0]


@law
def gyro_predict(c, s, w, gyro, dt: float) -> None:  # noqa: ARG001
    e = gyro_integration((s[EULER], s[EULER + 1], s[EULER + 2]), gyro, dt)
    s[EULER], s[EULER + 1], s[EULER + 2] = e[0], e[1], e[2]


@law
def gyro_update(c, s, w, euler) -> None:  # noqa: ARG001
    """Only the first measurement counts: it starts the integration."""
    if s[INIT] == 0.0:
        s[EULER], s[EULER + 1], s[EULER + 2] = euler[0], euler[1], euler[2]
        s[INIT] = 1.0


@law
def gyro_output(c, s):  # noqa: ARG001
    return (s[EULER], s[EULER + 1], s[EULER + 2]), (0.0, 0.0, 0.0)


def _spec():
    from sitl_iasmc.estimation.spec import Estimator

    return Estimator(
        name="gyro",
        state=(("euler", 3), ("initialised", 1)),
        constants=_constants,
        initial=_initial,
        predict=gyro_predict,
        update=gyro_update,
        output=gyro_output,
        summary="the raw gyro integrated from the first attitude measurement (the paper's gyro-only baseline)",
    )


SPEC = _spec()
