"""Where the fleet engine's compiled kernel is cached, without importing numba.

Compiled code is cached on disk, keyed by a hash of the sources the kernel may compile: every Python file
of the `sitl_iasmc` and `vehicle` packages (numba itself does not notice a change in a function called
from another file; hashing the whole tree needs no list of modules to keep up to date), plus the module
of every controller from outside the tree that the kernel flies. The folder is under the project's
cache (sitl_iasmc/cachedir.py): never next to the installed sources, so a read-only install caches too.
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import sys
from pathlib import Path

from sitl_iasmc.cachedir import cache_root

TREES = ("sitl_iasmc", "vehicle")


def _tree(package: str) -> list[Path]:
    spec = importlib.util.find_spec(package)
    assert spec is not None and spec.submodule_search_locations, package
    root = Path(next(iter(spec.submodule_search_locations)))
    return sorted(root.rglob("*.py"))


def _extra(controllers: tuple[str, ...], estimators_: tuple[str, ...]) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """The controllers and estimators beyond the built-in ones (their kernel is another: fleet/compose.py)."""
    from sitl_iasmc.control import registry
    from sitl_iasmc.estimation import registry as estimators
    from sitl_iasmc.fleet.compose import kinds_for  # (imports no numba)

    ctl, est = kinds_for(controllers, estimators_)
    return ctl[len(registry.built_in()) :], est[len(estimators.built_in()) :]


def _outside(extra: tuple[tuple[str, ...], tuple[str, ...]]) -> list[Path]:
    """The source files of the controllers and estimators not in the tree (and of the laws they call)."""
    if not (extra[0] or extra[1]):
        return []
    from sitl_iasmc import laws
    from sitl_iasmc.control import registry
    from sitl_iasmc.estimation import registry as estimators

    modules = {registry.get(name).step.__module__ for name in extra[0]}
    modules |= {estimators.get(name).update.__module__ for name in extra[1]}
    modules |= {fn.__module__ for fn in laws.REGISTRY}
    files = set()
    for name in modules:
        module = sys.modules.get(name)
        path = getattr(module, "__file__", None)
        if path and not any(f"{os.sep}{t}{os.sep}" in path for t in TREES):
            files.add(Path(path))
    return sorted(files)


def source_hash(controllers: tuple[str, ...] = (), estimators_: tuple[str, ...] = ()) -> str:
    extra = _extra(controllers, estimators_)
    h = hashlib.sha256(f"{sys.version}".encode())
    try:
        import importlib.metadata as md

        h.update(md.version("numba").encode())
    except Exception:  # noqa: BLE001 - no metadata: the hash of the sources alone
        pass
    h.update(repr(extra).encode())
    for f in [p for t in TREES for p in _tree(t)] + _outside(extra):
        h.update(str(f.name).encode())
        h.update(f.read_bytes())
    return h.hexdigest()[:16]


def cache_dir(controllers: tuple[str, ...] = (), estimators_: tuple[str, ...] = ()) -> Path:
    """The cache of the kernel of the built-in controllers and estimators, or of those plus these."""
    return cache_root() / f"fleet-{source_hash(controllers, estimators_)}"


def install_subfolder() -> str:
    """The folder numba keeps this install's kernel in, inside the cache: one per source folder, so a
    second checkout of the same version compiles its own (numba's UserProvidedCacheLocator
    .get_suitable_cache_subpath, restated here so that asking does not import numba)."""
    spec = importlib.util.find_spec("sitl_iasmc")
    assert spec is not None and spec.origin is not None
    folder = os.path.dirname(os.path.abspath(Path(spec.origin).parent / "fleet" / "kernel.py"))
    return "_".join([os.path.split(folder)[-1], hashlib.sha1(folder.encode()).hexdigest()])


def compiled_before(controllers: tuple[str, ...] = (), estimators_: tuple[str, ...] = ()) -> bool:
    """Whether this install already holds its compiled kernel (else the first fleet run compiles it)."""
    d = cache_dir(controllers, estimators_) / install_subfolder()
    return d.is_dir() and any(d.glob("kernel.fly_chunk-*.nbi"))
