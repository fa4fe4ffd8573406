"""The compiled kernel is cached outside the installed sources (a read-only install caches too), said so
while it compiles, and reused by the next process."""

import os
import subprocess
import sys
from pathlib import Path

import sitl_iasmc


def sim(cache: Path, out: Path):
    env = {**os.environ, "SITL_IASMC_CACHE_DIR": str(cache)}
    argv = [
        "sim",
        "--engine",
        "fleet",
        "--seeds",
        "2",
        "--set",
        "scenario.duration_s=1",
        "--no-figures",
        "--out",
        str(out),
    ]
    return subprocess.run(
        [sys.executable, "-m", "sitl_iasmc", *argv], capture_output=True, text=True, timeout=600, env=env
    )


def test_a_cold_cache_compiles_once_says_so_and_writes_nothing_beside_the_sources(tmp_path):
    package = Path(sitl_iasmc.__file__).parent
    before = set(package.rglob("*.nb[ic]"))
    first = sim(tmp_path / "cache", tmp_path / "a")
    assert first.returncode == 0, first.stderr
    assert "compiling the fleet engine" in first.stderr
    assert list((tmp_path / "cache").rglob("*.nbi")), "nothing cached where SITL_IASMC_CACHE_DIR points"
    again = sim(tmp_path / "cache", tmp_path / "b")
    assert again.returncode == 0 and "compiling" not in again.stderr, again.stderr
    assert set(package.rglob("*.nb[ic]")) == before  # never next to the installed sources
