"""Every estimator flies the same flight in both engines: the fleet kernel runs its laws compiled, the
scalar engine runs them in Python (the EKF: filterpy's filter). Metrics within 1e-9 relative."""

import pytest

from sitl_iasmc.estimation import registry
from sitl_iasmc.fleet import Flight, fly
from sitl_iasmc.metrics import run_metrics
from sitl_iasmc.params import load_params
from sitl_iasmc.sim import simulate


def _close(a, b, where):
    if isinstance(a, list):
        for x, y in zip(a, b):
            _close(x, y, where)
    elif isinstance(a, float):
        assert b == pytest.approx(a, rel=1e-9, abs=1e-12), where
    else:
        assert a == b, where


@pytest.mark.parametrize("estimator", registry.built_in())
@pytest.mark.parametrize("controller", ["iasmc", "pid"])
def test_fleet_equals_scalar_with_every_estimator(estimator, controller):
    params = load_params("paper-ekf", overrides=["scenario.duration_s=5", f"scenario.estimator={estimator}"])
    record, _ = simulate(params, controller, 2)
    scalar = run_metrics(record)
    fleet = fly([Flight(params, controller, 2)])[0].run
    for group in ("angles", "rates", "torque", "ekf", "gyro_only"):
        for key, v in scalar[group].items():
            _close(v, fleet[group][key], (estimator, controller, group, key))
    assert not fleet["flight"]["diverged"]
