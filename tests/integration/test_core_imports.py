"""Math never does I/O (tests/test_purity.py reads the sources): a fresh interpreter that loads the
cores has loaded no MAVLink and no plotting library."""

import subprocess
import sys


def test_loading_the_cores_pulls_in_no_mavlink_or_plotting():
    code = (
        "import sys; import sitl_iasmc.sim, sitl_iasmc.metrics, vehicle.model, vehicle.autopilot, vehicle.schedule,"
        " vehicle.onboard, vehicle.parameters, sitl_iasmc.companion, sitl_iasmc.param_server, sitl_iasmc.link.ftp;"
        "bad = [m for m in ('pymavlink', 'matplotlib') if m in sys.modules]; print(bad); sys.exit(1 if bad else 0)"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stdout + proc.stderr
