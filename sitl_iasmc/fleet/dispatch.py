"""The fleet kernel's one call into any rate loop: `rate_step(kind, c, s, ...)` -> the step of the
controller number `kind` of the kernel's set, generated as an if-chain over the specs' steps (numba
compiles each step into the kernel; a first-class function argument would not be cached by numba).

`composing()` names the set the kernel module being imported flies: the built-in controllers, unless
fleet/compose.py is building the kernel of another set.
"""

from __future__ import annotations

from numba.extending import register_jitable

from sitl_iasmc import laws
from sitl_iasmc.control import registry

_composing: tuple[str, ...] | None = None
_registered: set[int] = set()


def composing() -> tuple[str, ...]:
    return _composing if _composing is not None else registry.built_in()


def register_laws() -> None:
    """Every law known so far (a controller's module adds its own when imported), for numba."""
    for fn in laws.REGISTRY:
        if id(fn) not in _registered:
            register_jitable(fn)
            _registered.add(id(fn))


def rate_step(kinds: tuple[str, ...]):
    specs = [registry.get(name) for name in kinds]
    register_laws()
    steps = {}
    lines = ["def rate_step(kind, c, s, rate, rate_sp, rate_sp_dot, inertia, limit, dt, saturation):"]
    for n, spec in enumerate(specs):
        if id(spec.step) not in _registered:
            register_jitable(spec.step)
            _registered.add(id(spec.step))
        steps[f"step_{n}"] = spec.step
        lines.append(f"    {'if' if n == 0 else 'elif'} kind == {n}:  # {spec.name}")
        lines.append(f"        return step_{n}(c, s, rate, rate_sp, rate_sp_dot, inertia, limit, dt, saturation)")
    lines.append("    return step_0(c, s, rate, rate_sp, rate_sp_dot, inertia, limit, dt, saturation)")
    source = "\n".join(lines) + "\n"
    namespace = dict(steps)
    exec(compile(source, f"<sitl-iasmc rate-loop dispatch: {', '.join(kinds)}>", "exec"), namespace)  # noqa: S102
    return register_jitable(namespace["rate_step"])
