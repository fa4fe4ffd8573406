"""The fleet kernel's calls into any controller or estimator: `rate_step(kind, ...)` steps the controller
number `kind` of the kernel's set, `est_predict`, `est_update`, `est_output` the estimator number `kind`;
each generated as an if-chain over the specs' laws (numba compiles each law into the kernel; a kernel
taking a function as an argument would not be cached by numba).

`composing()` names the sets the kernel module being imported flies: the built-in controllers and
estimators, unless fleet/compose.py is building the kernel of other sets.
"""

from __future__ import annotations

from collections.abc import Callable

from numba.extending import register_jitable

from sitl_iasmc import laws
from sitl_iasmc.control import registry
from sitl_iasmc.estimation import registry as estimators

Kinds = tuple[tuple[str, ...], tuple[str, ...]]  # (controllers, estimators)
_composing: Kinds | None = None
_registered: set[int] = set()


def composing() -> Kinds:
    return _composing if _composing is not None else (registry.built_in(), estimators.built_in())


def register_laws() -> None:
    """Every law known so far (a controller's module adds its own when imported), for numba."""
    for fn in laws.REGISTRY:
        _register(fn)


def _register(fn: Callable) -> None:
    if id(fn) not in _registered:
        register_jitable(fn)
        _registered.add(id(fn))


def _chain(name: str, args: str, functions: list[tuple[str, Callable]]):
    """def name(kind, args): if kind == 0: return f0(args) elif ...: one of the functions by number."""
    lines = [f"def {name}(kind, {args}):"]
    for n, (label, fn) in enumerate(functions):
        _register(fn)
        lines.append(f"    {'if' if n == 0 else 'elif'} kind == {n}:  # {label}")
        lines.append(f"        return f_{n}({args})")
    lines.append(f"    return f_0({args})")
    namespace = {f"f_{n}": fn for n, (_, fn) in enumerate(functions)}
    labels = ", ".join(label for label, _ in functions)
    exec(compile("\n".join(lines) + "\n", f"<sitl-iasmc {name} dispatch: {labels}>", "exec"), namespace)  # noqa: S102
    return register_jitable(namespace[name])


def rate_step(kinds: Kinds):
    specs = [registry.get(name) for name in kinds[0]]
    register_laws()
    return _chain(
        "rate_step",
        "c, s, rate, rate_sp, rate_sp_dot, inertia, limit, dt, saturation",
        [(s.name, s.step) for s in specs],
    )


def estimator_steps(kinds: Kinds):
    """(est_predict, est_update, est_output) over the set's estimators."""
    specs = [estimators.get(name) for name in kinds[1]]
    register_laws()
    return (
        _chain("est_predict", "c, s, w, gyro, dt", [(s.name, s.predict) for s in specs]),
        _chain("est_update", "c, s, w, euler", [(s.name, s.update) for s in specs]),
        _chain("est_output", "c, s", [(s.name, s.output) for s in specs]),
    )
