"""A controller from outside the tree, as a user adds one: the example package examples/indi installed
with pip (into a scratch folder on PYTHONPATH: the same entry-point lookup as site-packages, and the
project's environment is left as it was), its own tests run against it; and the same module given as
`--controller module.path:Name` from PYTHONPATH, not installed; and an estimator given that way."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "indi"

pytestmark = pytest.mark.timeout(1500)


def _env(*paths: Path) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("SITL_IASMC_CONTROLLERS", "SITL_IASMC_ESTIMATORS")}
    env["PYTHONPATH"] = os.pathsep.join([*map(str, paths), str(ROOT)])
    return env


def _run(argv: list[str], env: dict[str, str], cwd: Path | None = None, timeout: float = 600):
    return subprocess.run(argv, capture_output=True, text=True, timeout=timeout, env=env, cwd=cwd)


def _sim(out: Path, env: dict[str, str], *flags: str):
    return _run([sys.executable, "-m", "sitl_iasmc", "sim", *flags, "--no-figures", "--out", str(out)], env)


def _both_engines(tmp_path: Path, env: dict[str, str], *flags: str) -> dict[str, dict]:
    """metrics.json and params.json of the same flights in the scalar and the fleet engine."""
    got = {}
    for engine in ("scalar", "fleet"):
        r = _sim(tmp_path / engine, env, *flags, "--engine", engine)
        assert r.returncode == 0, r.stderr
        got[engine] = {
            "runs": json.loads((tmp_path / engine / "metrics.json").read_text())["runs"],
            "params": json.loads((tmp_path / engine / "params.json").read_text())["params"],
        }
    return got


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> Path:
    target = tmp_path_factory.mktemp("site")
    pip = [sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--target", str(target), str(EXAMPLE)]
    r = _run(pip, dict(os.environ), timeout=300)
    assert r.returncode == 0, r.stderr
    assert list(target.glob("sitl_iasmc_indi-*.dist-info")), "pip installed no distribution"
    return target


def test_the_installed_example_passes_its_own_tests(installed, tmp_path):
    argv = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", str(EXAMPLE / "tests")]
    r = _run([*argv, "--rootdir", str(EXAMPLE)], _env(installed), cwd=tmp_path, timeout=1400)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-2000:]
    assert "6 passed" in r.stdout, r.stdout[-1000:]


def test_a_module_path_controller_flies_in_both_engines_alike(tmp_path):
    flags = ("--controller", "sitl_iasmc_indi:CONTROLLER", "--seeds", "2", "--set", "scenario.duration_s=3")
    got = _both_engines(tmp_path, _env(EXAMPLE), *flags)  # on PYTHONPATH, not installed: no entry point
    for a, b in zip(got["scalar"]["runs"], got["fleet"]["runs"]):
        assert a["controller"] == b["controller"] == "indi"
        for x, y in zip(a["angles"]["rmse_after_2s_deg"], b["angles"]["rmse_after_2s_deg"]):
            assert y == pytest.approx(x, rel=1e-9)


def test_an_estimator_from_pythonpath_flies_in_both_engines_alike(tmp_path):
    (tmp_path / "my_estimator.py").write_text(
        "import dataclasses\n"
        "from sitl_iasmc.estimation.mahony import SPEC as _MAHONY\n"
        "SPEC = dataclasses.replace(_MAHONY, name='mine', summary='Mahony under another name')\n"
    )
    got = _both_engines(tmp_path, _env(tmp_path), "--estimator", "my_estimator:SPEC", "--set", "scenario.duration_s=3")
    assert got["scalar"]["params"]["scenario"]["estimator"] == got["fleet"]["params"]["scenario"]["estimator"] == "mine"
    for x, y in zip(got["scalar"]["runs"][0]["ekf"]["rmse_deg"], got["fleet"]["runs"][0]["ekf"]["rmse_deg"]):
        assert y == pytest.approx(x, rel=1e-9)


def test_an_unknown_broken_or_uncompilable_controller_is_one_line(tmp_path):
    (tmp_path / "broken_ctl.py").write_text("from sitl_iasmc.examples_missing import nothing\n")
    (tmp_path / "uncompilable.py").write_text(
        "import dataclasses\n"
        "from sitl_iasmc_indi import CONTROLLER as _C\n"
        "def step(c, s, rate, rate_sp, rate_sp_dot, inertia, limit, dt, saturation):\n"
        "    d = {'a': object()}\n"
        "    return (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (False, False, False)\n"
        "CONTROLLER = dataclasses.replace(_C, name='uncompilable', step=step)\n"
    )
    env = _env(tmp_path, EXAMPLE)
    short = ("--set", "scenario.duration_s=1")
    cases = [
        (["--controller", "nope"], "unknown controller 'nope'"),
        (["--controller", "broken_ctl:CONTROLLER"], "cannot import broken_ctl"),
        (
            ["--controller", "uncompilable:CONTROLLER", "--engine", "fleet"],
            "the fleet engine cannot compile controller uncompilable",
        ),
    ]
    for argv, message in cases:
        r = _sim(tmp_path / "o", env, *argv, *short)
        errors = [ln for ln in r.stderr.splitlines() if "error" in ln]
        assert r.returncode == 2 and message in r.stderr and "Traceback" not in r.stderr, (argv, r.stderr[-2000:])
        assert len(errors) == 1, r.stderr
    # the one numba cannot compile still flies in the scalar engine
    ok = _sim(tmp_path / "s", env, "--controller", "uncompilable:CONTROLLER", "--engine", "scalar", *short)
    assert ok.returncode == 0, ok.stderr


def test_a_module_path_controller_flies_through_the_two_processes(tmp_path):
    """`run` starts the vehicle and controller processes: the path reaches the controller's through
    $SITL_IASMC_CONTROLLERS."""
    argv = [sys.executable, "-m", "sitl_iasmc", "run", "--controller", "sitl_iasmc_indi:CONTROLLER"]
    r = _run([*argv, "--set", "scenario.duration_s=3", "--no-figures", "--out", str(tmp_path)], _env(EXAMPLE))
    assert r.returncode == 0, r.stderr
    run = json.loads((tmp_path / "metrics.json").read_text())["runs"][0]
    assert run["controller"] == "indi" and run["mode"] == "lockstep" and run["flight"]["completed"]


def test_a_module_path_controller_flies_in_a_sweep_on_dask_workers_and_params_lists_it(tmp_path):
    """A sweep's Dask worker processes load the path from $SITL_IASMC_CONTROLLERS; `params` lists the
    section of a path named there."""
    env = _env(EXAMPLE)
    argv = [sys.executable, "-m", "sitl_iasmc", "sweep", "--controller", "sitl_iasmc_indi:CONTROLLER", "--seeds", "4"]
    argv += ["--grid", "indi.rate_gain_per_s=20,30", "--set", "scenario.duration_s=2", "--workers", "1"]
    r = _run([*argv, "--no-figures", "--out", str(tmp_path / "s")], env)
    assert r.returncode == 0, r.stderr[-2000:]
    rows = [ln for ln in (tmp_path / "s" / "summary.csv").read_text().splitlines() if "indi" in ln]
    assert len(rows) >= 2, rows  # a row per grid point
    listed = _run(
        [sys.executable, "-m", "sitl_iasmc", "params", "indi"],
        dict(env, SITL_IASMC_CONTROLLERS="sitl_iasmc_indi:CONTROLLER"),
    )
    assert listed.returncode == 0, listed.stderr
    assert "indi.rate_gain_per_s" in listed.stdout and "1/s" in listed.stdout, listed.stdout
