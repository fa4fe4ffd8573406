"""Every attitude estimator by name: the built-in ones (the EKF, the gyro integrator, Mahony's explicit
complementary filter), those installed through the entry-point group `sitl_iasmc.estimators`, and
`--estimator module.path:Name` (remembered in $SITL_IASMC_ESTIMATORS for child processes)."""

from __future__ import annotations

from sitl_iasmc.estimation.spec import MAX_STATE, Estimator
from sitl_iasmc.params import ParamError
from sitl_iasmc.plugins import Registry, check_common

BUILT_IN = ("sitl_iasmc.estimation.ekf_spec", "sitl_iasmc.estimation.gyro_only", "sitl_iasmc.estimation.mahony")


def validate(spec: object, source: str) -> None:
    if not isinstance(spec, Estimator):
        raise ParamError(f"{source}: expected a sitl_iasmc.estimation.spec.Estimator (got {type(spec).__name__})")
    check_common("estimator", spec, spec.params, source)
    if spec.state_width > MAX_STATE:
        raise ParamError(f"{source}: {spec.name}'s state has {spec.state_width} floats; at most {MAX_STATE}")
    if spec.params is not None and not spec.section:
        raise ParamError(f"{source}: {spec.name} has params but no section name")


REGISTRY = Registry("estimator", "--estimator", "sitl_iasmc.estimators", "SITL_IASMC_ESTIMATORS", BUILT_IN, validate)
estimators, names, built_in, get, canonical, argument = (
    REGISTRY.all,
    REGISTRY.names,
    REGISTRY.built_in,
    REGISTRY.get,
    REGISTRY.canonical,
    REGISTRY.argument,
)
