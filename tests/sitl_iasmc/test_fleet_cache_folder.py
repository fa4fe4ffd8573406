"""The fleet's cache knows whether *this* install compiled its kernel: numba keeps one folder per source
folder, so a second checkout of the same version must compile (and say so) even though the version's
cache folder holds another checkout's kernel."""

from __future__ import annotations

import sys

from numba.core.caching import UserProvidedCacheLocator

from sitl_iasmc.fleet import cache


def test_the_install_folder_is_numbas_own():
    kernel = sys.modules["sitl_iasmc"].__file__.replace("__init__.py", "fleet/kernel.py")
    assert cache.install_subfolder() == UserProvidedCacheLocator.get_suitable_cache_subpath(kernel)


def test_another_checkouts_index_is_not_ours(tmp_path, monkeypatch):
    monkeypatch.setenv("SITL_IASMC_CACHE_DIR", str(tmp_path))
    version = cache.cache_dir()
    other = version / "fleet_0123456789abcdef0123456789abcdef01234567"  # another source folder's kernel
    other.mkdir(parents=True)
    (other / "kernel.fly_chunk-300.py311.nbi").write_bytes(b"")
    assert not cache.compiled_before()
    ours = version / cache.install_subfolder()
    ours.mkdir()
    (ours / "kernel.f32-142.py311.nbi").write_bytes(b"")  # a helper's index is not the kernel's
    assert not cache.compiled_before()
    (ours / "kernel.fly_chunk-300.py311.nbi").write_bytes(b"")
    assert cache.compiled_before()
