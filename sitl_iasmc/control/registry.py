"""Every controller a command can fly, by name: the four built in, those installed through the entry-point
group `sitl_iasmc.controllers` (a package's `[project.entry-points."sitl_iasmc.controllers"]` naming a
`Controller`), and any `module.path:Name` given as `--controller` (code on PYTHONPATH, not installed).

A `module.path:Name` is remembered in $SITL_IASMC_CONTROLLERS (paths separated by commas), so the processes
and Dask workers this process starts find it too; a user may set it as well. Loading is lazy: importing
this module imports no controller; the first question about them loads them all, once.
"""

from __future__ import annotations

import dataclasses

from sitl_iasmc.control.spec import MAX_STATE, Controller
from sitl_iasmc.params import BASE_SECTIONS, ParamError
from sitl_iasmc.plugins import Registry, check_common

BUILT_IN = ("sitl_iasmc.control.iasmc", "sitl_iasmc.control.smc", "sitl_iasmc.control.pid", "sitl_iasmc.control.esmc")


def validate(spec: object, source: str) -> None:
    """A spec a command can fly, or a one-line ParamError saying what is wrong with it."""
    if not isinstance(spec, Controller):
        raise ParamError(f"{source}: expected a sitl_iasmc.control.spec.Controller (got {type(spec).__name__})")
    check_common("controller", spec, spec.params, source)
    if spec.name in BASE_SECTIONS or spec.name in ("truth", "uncertainty", "all"):
        raise ParamError(f"{source}: controller name {spec.name!r} is taken by a parameter section or keyword")
    if spec.state_width > MAX_STATE:
        raise ParamError(f"{source}: {spec.name}'s state has {spec.state_width} floats; at most {MAX_STATE}")
    if spec.gain_block and spec.gain_block not in spec.state_blocks:
        raise ParamError(f"{source}: {spec.name}'s gain_block {spec.gain_block!r} is not a block of its state")
    for f in dataclasses.fields(spec.params):
        if f.default is dataclasses.MISSING:
            raise ParamError(f"{source}: {spec.name}.{f.name} needs a default")
        p = f.metadata.get("param")
        if p is not None and (len(p.prefix) > 14 or p.prefix.startswith(("OL_", "CTL_"))):
            raise ParamError(
                f"{source}: {spec.name}.{f.name}'s parameter name {p.prefix!r} must be at most 14 characters "
                "(16 with the axis) and not start with OL_ or CTL_ (the outer loop's and the torque limits')"
            )


REGISTRY = Registry(
    "controller", "--controller", "sitl_iasmc.controllers", "SITL_IASMC_CONTROLLERS", BUILT_IN, validate
)
controllers, names, built_in, get, canonical, argument = (
    REGISTRY.all,
    REGISTRY.names,
    REGISTRY.built_in,
    REGISTRY.get,
    REGISTRY.canonical,
    REGISTRY.argument,
)


def argument_or_all(value: str) -> str:
    return "all" if value == "all" else argument(value)


def shows_gain(name: str) -> bool:
    """Whether the controller's telemetry has a gain (tables and figures show it); unknown names: yes."""
    spec = controllers().get(name)
    return spec is None or bool(spec.gain_block)


def gain_bound(name: str, params) -> tuple[float, ...] | None:
    """The bound of the controller's gain in these params (its spec's gain_bound_key), if it has one."""
    spec = controllers().get(name)
    if spec is None or not spec.gain_bound_key or params is None:
        return None
    return getattr(getattr(params, spec.section), spec.gain_bound_key)
