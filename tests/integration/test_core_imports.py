"""Math never does I/O (tests/test_purity.py reads the sources): a fresh interpreter that loads the
cores has loaded no MAVLink and no plotting library."""

import subprocess
import sys


def _exits_0(code: str) -> None:
    """`code` in a fresh interpreter, which exits 1 (printing what it found) if the check fails."""
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_loading_the_cores_pulls_in_no_mavlink_or_plotting():
    code = (
        "import sys; import sitl_iasmc.sim, sitl_iasmc.metrics, vehicle.model, vehicle.autopilot, vehicle.schedule,"
        " vehicle.onboard, vehicle.parameters, sitl_iasmc.companion, sitl_iasmc.param_server, sitl_iasmc.link.ftp;"
        "bad = [m for m in ('pymavlink', 'matplotlib') if m in sys.modules]; print(bad); sys.exit(1 if bad else 0)"
    )
    _exits_0(code)


def test_the_ekf_imports_without_the_rest_of_filterpy_and_the_rest_is_there_when_asked_for():
    """sitl_iasmc/estimation/filterpy_import.py: filterpy's EKF without scipy.stats or scipy.ndimage (its
    package imports both through subpackages the EKF never uses); imported later, they are the real ones."""
    code = (
        "import sys; from sitl_iasmc.estimation.filterpy_import import extended_kalman_filter as e; EKF = e();"
        "skipped = [m for m in ('scipy.stats', 'scipy.ndimage') if m in sys.modules];"
        "import filterpy.stats, filterpy.discrete_bayes;"
        "real = filterpy.stats.logpdf.__module__ == 'filterpy.stats.stats' and 'scipy.ndimage' in sys.modules;"
        "print(EKF.__name__, skipped, real); sys.exit(0 if EKF.__name__ == 'ExtendedKalmanFilter' and not skipped"
        " and real else 1)"
    )
    _exits_0(code)


def test_the_command_line_loads_no_mavlink_until_a_command_talks_it():
    """Every command's parser is built at each start (`sitl-iasmc sim`, `sweep`, each Dask task's process
    is one); --health's default is read from the environment without the link layer, so a command that
    never talks MAVLink never loads pymavlink (about 0.2 s a start): its parser, and a fleet flight."""
    code = (
        "import sys; from sitl_iasmc.cli import build_parser; build_parser();"
        "from sitl_iasmc.fleet import Flight, fly; from sitl_iasmc.params import load_params;"
        "import dataclasses; p = load_params('paper-attitude');"
        "fly([Flight(p.replace(scenario=dataclasses.replace(p.scenario, duration_s=0.01)), 'iasmc', 1)]);"
        "bad = [m for m in ('pymavlink', 'sitl_iasmc.link.health') if m in sys.modules]; print(bad);"
        "sys.exit(1 if bad else 0)"
    )
    _exits_0(code)
