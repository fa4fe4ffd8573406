"""Math never does I/O: the cores, and the protocol logic the processes call (autopilot rules, handshake,
parameter server, lockstep schedule), import no socket, pymavlink, matplotlib or clock. (What a fresh
interpreter loads with them: tests/integration/test_core_imports.py.)"""

import ast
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
    *[ROOT / "sitl_iasmc" / "margins" / f for f in ("search.py", "perturbations.py")],
    *[ROOT / "sitl_iasmc" / "stacks" / f for f in ("layout.py", "pilot.py", "betaflight/protocol.py")],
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
