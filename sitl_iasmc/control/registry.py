"""Every controller a command can fly, by name: the four built in, those installed through the entry-point
group `sitl_iasmc.controllers` (a package's `[project.entry-points."sitl_iasmc.controllers"]` naming a
`Controller`), and any `module.path:Name` given as `--controller` (code on PYTHONPATH, not installed).

A `module.path:Name` is remembered in $SITL_IASMC_CONTROLLERS (paths separated by commas), so the processes
and Dask workers this process starts find it too; a user may set it as well. Loading is lazy: importing
this module imports no controller; the first question about them loads them all, once.
"""

from __future__ import annotations

import dataclasses
import difflib
import importlib
import os
import re
import sys

from sitl_iasmc.control.spec import MAX_STATE, Controller
from sitl_iasmc.params import BASE_SECTIONS, ParamError

BUILT_IN = ("sitl_iasmc.control.iasmc", "sitl_iasmc.control.smc", "sitl_iasmc.control.pid", "sitl_iasmc.control.esmc")
GROUP = "sitl_iasmc.controllers"
ENV = "SITL_IASMC_CONTROLLERS"
_NAME = re.compile(r"^[a-z][a-z0-9_]{0,15}$")

_loaded: dict[str, Controller] | None = None
_paths: dict[str, str] = {}  # module.path:Name -> the controller's name


def controllers() -> dict[str, Controller]:
    """name -> spec, the built-in ones first (in the order `--controller all` flies them)."""
    global _loaded
    if _loaded is None:
        _loaded = {}
        for module in BUILT_IN:
            _add(importlib.import_module(module).CONTROLLER, "built in")
        _load_entry_points()
        for path in filter(None, (p.strip() for p in os.environ.get(ENV, "").split(","))):
            try:
                _resolve_path(path)
            except ParamError as exc:
                print(f"sitl-iasmc: warning: ${ENV}: {exc}", file=sys.stderr)
    return _loaded


def names() -> tuple[str, ...]:
    return tuple(controllers())


def built_in() -> tuple[str, ...]:
    return tuple(n for n, c in controllers().items() if c.source == "built in")


def get(name: str) -> Controller:
    """The spec of `name` (or of `module.path:Name`, loaded and registered); a one-line ParamError if none."""
    if ":" in name:
        return controllers()[_resolve_path(name)]
    found = controllers().get(name)
    if found is None:
        known = ", ".join(controllers())
        close = difflib.get_close_matches(name, list(controllers()), n=1)
        hint = f"did you mean {close[0]}? " if close else ""
        raise ParamError(
            f"unknown controller {name!r} ({hint}known: {known}; or module.path:Name for one on PYTHONPATH)"
        )
    return found


def canonical(name: str) -> str:
    """`--controller`'s value as the name flights and results carry."""
    return get(name).name


def _resolve_path(path: str) -> str:
    if path in _paths:
        return _paths[path]
    module, _, attr = path.partition(":")
    if not module or not attr:
        raise ParamError(f"--controller {path}: expected module.path:Name (e.g. mypkg.sta:CONTROLLER)")
    try:
        mod = importlib.import_module(module)
    except Exception as exc:  # noqa: BLE001 - a user's module: say what failed, in one line
        raise ParamError(f"--controller {path}: cannot import {module} ({type(exc).__name__}: {exc})") from None
    spec = getattr(mod, attr, None)
    if spec is None:
        raise ParamError(f"--controller {path}: {module} has no {attr}")
    _add(spec, path)
    _paths[path] = spec.name
    known = [p for p in os.environ.get(ENV, "").split(",") if p]
    if path not in known:  # the processes and workers this one starts load it too
        os.environ[ENV] = ",".join([*known, path])
    return spec.name


def _load_entry_points() -> None:
    from importlib.metadata import entry_points

    for ep in entry_points(group=GROUP):
        try:
            _add(ep.load(), f"entry point {ep.name} = {ep.value}")
        except Exception as exc:  # noqa: BLE001 - one broken package must not stop every command
            print(
                f"sitl-iasmc: warning: controller entry point {ep.name} ({ep.value}) not loaded: {exc}", file=sys.stderr
            )


def _add(spec: object, source: str) -> None:
    assert _loaded is not None
    validate(spec, source)
    assert isinstance(spec, Controller)
    existing = _loaded.get(spec.name)
    if existing is not None:
        if existing.step is spec.step and existing.params is spec.params:
            return  # the same controller, reached twice (an entry point and its path)
        raise ParamError(f"{source}: a controller named {spec.name!r} exists already ({existing.source})")
    _loaded[spec.name] = dataclasses.replace(spec, source=source)


def validate(spec: object, source: str) -> None:
    """A spec a command can fly, or a one-line ParamError saying what is wrong with it."""
    if not isinstance(spec, Controller):
        raise ParamError(f"{source}: expected a sitl_iasmc.control.spec.Controller (got {type(spec).__name__})")
    if not _NAME.match(spec.name):
        raise ParamError(f"{source}: controller name {spec.name!r} must be lower case letters, digits, _ (<= 16)")
    if spec.name in BASE_SECTIONS or spec.name in ("truth", "uncertainty", "all"):
        raise ParamError(f"{source}: controller name {spec.name!r} is taken by a parameter section or keyword")
    if not (dataclasses.is_dataclass(spec.params) and spec.params.__dataclass_params__.frozen):  # type: ignore[attr-defined]
        raise ParamError(f"{source}: {spec.name}'s params must be a frozen dataclass (@dataclass(frozen=True))")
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


def argument(value: str) -> str:
    """argparse's `type` for --controller: the controller's name, or its one-line error."""
    import argparse

    try:
        return canonical(value)
    except ParamError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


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
