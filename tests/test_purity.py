"""Math never does I/O: the cores, and the protocol logic the processes call (autopilot rules, handshake,
parameter server, lockstep schedule), import no socket, pymavlink, matplotlib or clock."""

import ast
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PURE = [
    *sorted((ROOT / "sitl_iasmc" / "control").glob("*.py")),
    *sorted((ROOT / "sitl_iasmc" / "estimation").glob("*.py")),
    ROOT / "sitl_iasmc" / "allocation.py",
    ROOT / "sitl_iasmc" / "frames.py",
    ROOT / "sitl_iasmc" / "reference.py",
    ROOT / "sitl_iasmc" / "metrics.py",
    ROOT / "sitl_iasmc" / "samples.py",
    ROOT / "sitl_iasmc" / "link" / "wire.py",
    *[ROOT / "vehicle" / f for f in ("plant.py", "rotors.py", "sensors.py", "disturbance.py", "noise.py", "model.py")],
    # the protocol logic: typed messages in and out, the time passed in
    *[ROOT / "sitl_iasmc" / f for f in ("mavconst.py", "messages.py", "cadence.py", "companion.py", "param_server.py")],
    ROOT / "sitl_iasmc" / "link" / "ftp.py",
    *[ROOT / "vehicle" / f for f in ("autopilot.py", "streams.py", "schedule.py", "onboard.py", "parameters.py")],
]
FORBIDDEN = {
    "socket",
    "pymavlink",
    "matplotlib",
    "time",
    "datetime",
    "asyncio",
    "select",
    "selectors",
    "threading",
    "subprocess",
}


def imported_modules(path: Path) -> set[str]:
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module.split(".")[0])
    return names


def test_core_sources_import_nothing_forbidden():
    assert len(PURE) > 25
    for path in PURE:
        bad = imported_modules(path) & FORBIDDEN
        assert not bad, f"{path.relative_to(ROOT)} imports {bad}"


def test_loading_the_cores_pulls_in_no_mavlink_or_plotting():
    code = (
        "import sys; import sitl_iasmc.sim, sitl_iasmc.metrics, vehicle.model, vehicle.autopilot, vehicle.schedule,"
        " vehicle.onboard, vehicle.parameters, sitl_iasmc.companion, sitl_iasmc.param_server, sitl_iasmc.link.ftp;"
        "bad = [m for m in ('pymavlink', 'matplotlib') if m in sys.modules]; print(bad); sys.exit(1 if bad else 0)"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stdout + proc.stderr
