"""The fleet kernel for a set of controllers: fleet/kernel.py, with the dispatch of that set.

The built-in controllers' kernel is the module sitl_iasmc.fleet.kernel itself. A flight of another
controller (an entry point's, a module.path:Name) flies in a kernel of the built-in ones plus the ones
asked for: kernel.py's source executed again as a module of its own, its dispatch built for that set and
its compiled code cached in that set's folder (fleet/cache.py). A controller numba cannot compile fails
here, in one line naming it, and flies in the scalar engine only.
"""

from __future__ import annotations

import hashlib
import importlib.util
import sys
from collections.abc import Iterable
from types import ModuleType

from sitl_iasmc.control import registry
from sitl_iasmc.estimation import registry as estimators
from sitl_iasmc.params import ParamError

Kinds = tuple[tuple[str, ...], tuple[str, ...]]  # (controllers, estimators)
_kernels: dict[Kinds, ModuleType] = {}


class CompileError(ParamError):
    """A controller the fleet engine cannot compile (fly it with --engine scalar)."""


def kinds_for(controllers: Iterable[str], estimators_: Iterable[str] = ()) -> Kinds:
    """The kernel's sets for these controllers and estimators: the built-in ones, then the others by name."""
    built_in = registry.built_in()
    extra = sorted({registry.canonical(c) for c in controllers} - set(built_in))
    est_built_in = estimators.built_in()
    est_extra = sorted({estimators.canonical(e) for e in estimators_} - set(est_built_in))
    return (*built_in, *extra), (*est_built_in, *est_extra)


def kernel_for(kinds: Kinds) -> ModuleType:
    if kinds in _kernels:
        return _kernels[kinds]
    from sitl_iasmc.fleet import dispatch, jit
    from sitl_iasmc.fleet import kernel as built_in_kernel

    if kinds == built_in_kernel.KINDS:
        _kernels[kinds] = built_in_kernel
        return built_in_kernel
    name = "sitl_iasmc.fleet._kernel_" + hashlib.sha256(repr(kinds).encode()).hexdigest()[:12]
    spec = importlib.util.spec_from_file_location(name, built_in_kernel.__file__)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    previous = jit.numba.config.CACHE_DIR
    dispatch._composing = kinds
    try:
        jit.use_cache_of(kinds)
        sys.modules[name] = module
        spec.loader.exec_module(module)
    finally:
        dispatch._composing = None
        jit.numba.config.CACHE_DIR = previous
    _kernels[kinds] = module
    return module


def compile_error(exc: Exception, kinds: Kinds) -> CompileError:
    """numba's error while compiling a kernel, as one line naming the controllers and estimators from
    outside the tree it was compiling."""
    lines = [ln.strip() for ln in str(exc).splitlines() if ln.strip()]
    boring = ("Failed in nopython mode", "During:", "File ", "^", "Enable logging")
    useful = next((ln for ln in lines if not ln.startswith(boring)), lines[0] if lines else type(exc).__name__)
    extra = [f"controller {k}" for k in kinds[0] if k not in registry.built_in()]
    extra += [f"estimator {k}" for k in kinds[1] if k not in estimators.built_in()]
    who = ", ".join(extra) or "the built-in controllers"
    return CompileError(
        f"the fleet engine cannot compile {who} with numba ({useful[:200]}); "
        "fly it with --engine scalar, or make its laws ones numba accepts (docs/controllers.md)"
    )
