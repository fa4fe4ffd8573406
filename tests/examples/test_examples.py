"""A controller from outside the tree, as a user adds one: the example package examples/indi installed
with pip (into a scratch folder on PYTHONPATH: the same entry-point lookup as site-packages, and the
project's environment is left as it was), its own tests run against it; and the same module given as
`--controller module.path:Name` from PYTHONPATH, not installed."""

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


def _env(path: Path) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k != "SITL_IASMC_CONTROLLERS"}
    env["PYTHONPATH"] = os.pathsep.join([str(path), str(ROOT)])
    return env


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> Path:
    target = tmp_path_factory.mktemp("site")
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "install",
            "--quiet",
            "--no-deps",
            "--target",
            str(target),
            str(EXAMPLE),
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0, r.stderr
    assert list(target.glob("sitl_iasmc_indi-*.dist-info")), "pip installed no distribution"
    return target


def test_the_installed_example_passes_its_own_tests(installed, tmp_path):
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "pytest",
            "-q",
            "-p",
            "no:cacheprovider",
            str(EXAMPLE / "tests"),
            "--rootdir",
            str(EXAMPLE),
        ],
        capture_output=True,
        text=True,
        timeout=1400,
        env=_env(installed),
        cwd=tmp_path,
    )
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-2000:]
    assert "6 passed" in r.stdout, r.stdout[-1000:]


def test_a_module_path_controller_flies_in_both_engines_alike(tmp_path):
    env = _env(EXAMPLE)  # on PYTHONPATH, not installed: no entry point
    runs = {}
    for engine in ("scalar", "fleet"):
        out = tmp_path / engine
        r = subprocess.run(
            [
                sys.executable,
                "-m",
                "sitl_iasmc",
                "sim",
                "--controller",
                "sitl_iasmc_indi:CONTROLLER",
                "--engine",
                engine,
                "--seeds",
                "2",
                "--set",
                "scenario.duration_s=3",
                "--no-figures",
                "--out",
                str(out),
            ],
            capture_output=True,
            text=True,
            timeout=600,
            env=env,
        )
        assert r.returncode == 0, r.stderr
        runs[engine] = json.loads((out / "metrics.json").read_text())["runs"]
    for a, b in zip(runs["scalar"], runs["fleet"]):
        assert a["controller"] == b["controller"] == "indi"
        for x, y in zip(a["angles"]["rmse_after_2s_deg"], b["angles"]["rmse_after_2s_deg"]):
            assert y == pytest.approx(x, rel=1e-9)


def test_an_unknown_or_broken_controller_is_one_line(tmp_path):
    (tmp_path / "broken_ctl.py").write_text("from sitl_iasmc.examples_missing import nothing\n")
    (tmp_path / "uncompilable.py").write_text(
        "from sitl_iasmc_indi import CONTROLLER as _C\n"
        "import dataclasses\n"
        "def step(c, s, rate, rate_sp, rate_sp_dot, inertia, limit, dt, saturation):\n"
        "    d = {'a': object()}\n"
        "    return (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (False, False, False)\n"
        "CONTROLLER = dataclasses.replace(_C, name='uncompilable', step=step)\n"
    )
    env = _env(tmp_path)
    env["PYTHONPATH"] += os.pathsep + str(EXAMPLE)
    cases = [
        (["--controller", "nope"], "unknown controller 'nope'"),
        (["--controller", "broken_ctl:CONTROLLER"], "cannot import broken_ctl"),
        (
            ["--controller", "uncompilable:CONTROLLER", "--engine", "fleet"],
            "the fleet engine cannot compile controller uncompilable",
        ),
    ]
    for argv, message in cases:
        r = subprocess.run(
            [
                sys.executable,
                "-m",
                "sitl_iasmc",
                "sim",
                *argv,
                "--set",
                "scenario.duration_s=1",
                "--no-figures",
                "--out",
                str(tmp_path / "o"),
            ],
            capture_output=True,
            text=True,
            timeout=600,
            env=env,
        )
        lines = [ln for ln in r.stderr.splitlines() if ln.startswith("sitl-iasmc") and "warning" not in ln]
        assert r.returncode == 2 and message in r.stderr and "Traceback" not in r.stderr, (argv, r.stderr[-2000:])
        assert len([ln for ln in lines if "error" in ln]) == 1, r.stderr
    ok = subprocess.run(  # the one numba cannot compile still flies in the scalar engine
        [
            sys.executable,
            "-m",
            "sitl_iasmc",
            "sim",
            "--controller",
            "uncompilable:CONTROLLER",
            "--engine",
            "scalar",
            "--set",
            "scenario.duration_s=0.2",
            "--no-figures",
            "--out",
            str(tmp_path / "s"),
        ],
        capture_output=True,
        text=True,
        timeout=600,
        env=env,
    )
    assert ok.returncode == 0, ok.stderr


def test_an_estimator_from_pythonpath_flies_in_both_engines_alike(tmp_path):
    (tmp_path / "my_estimator.py").write_text(
        "import dataclasses\n"
        "from sitl_iasmc.estimation.mahony import SPEC as _MAHONY\n"
        "SPEC = dataclasses.replace(_MAHONY, name='mine', summary='Mahony under another name')\n"
    )
    runs = {}
    for engine in ("scalar", "fleet"):
        out = tmp_path / engine
        r = subprocess.run(
            [
                sys.executable,
                "-m",
                "sitl_iasmc",
                "sim",
                "--estimator",
                "my_estimator:SPEC",
                "--engine",
                engine,
                "--set",
                "scenario.duration_s=3",
                "--no-figures",
                "--out",
                str(out),
            ],
            capture_output=True,
            text=True,
            timeout=600,
            env=_env(tmp_path),
        )
        assert r.returncode == 0, r.stderr
        runs[engine] = json.loads((out / "metrics.json").read_text())["runs"][0]
        assert json.loads((out / "params.json").read_text())["params"]["scenario"]["estimator"] == "mine"
    for x, y in zip(runs["scalar"]["ekf"]["rmse_deg"], runs["fleet"]["ekf"]["rmse_deg"]):
        assert y == pytest.approx(x, rel=1e-9)
