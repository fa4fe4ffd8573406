import sys
from pathlib import Path

import pytest

from sitl_iasmc.params import load_params

# pytest keeps a test module's rewritten bytecode (its assertions made to explain themselves) only where
# bytecode may be written: under PYTHONDONTWRITEBYTECODE, set in many containers, each pytest process
# rewrote all ~200 test modules again (collection 8.8 CPU-s a process, 3.8 with them kept; `make test`
# starts seven). This process only: the commands the tests start keep the environment's setting.
sys.dont_write_bytecode = False

TESTS = Path(__file__).resolve().parent
# A test's marker is its folder's: integration (real processes on loopback, or one whole engine held
# against another: fleet/ flies ~100 flights in both engines and compiles in a fresh cache), interop
# (third-party peers), docker (the image and compose files), docs (the site and its tutorials' commands);
# everything else is a unit test (`make test-fast`).
# A test marked `serial` races the wall clock (a real-time flight, a deadline of 100 ms): `make test`
# (tests/suite.sh) runs the rest on every core at the lowest CPU priority (pytest-xdist: a file to a
# worker, the docs' pages one by one) and meanwhile the serial ones side by side, a file to a worker, as
# their processes mostly wait (136 CPU-s in 307 s of them, measured). A test marked `alone` (and so
# `serial`) needs the machine to itself: Betaflight's firmware on its own clock and fixed ports lost
# control beside another real-time flight and beside the rest (at nice 19, and at SCHED_IDLE), MAVProxy
# (a Python ground station) dropped real-time messages, and under a flood of datagrams in real time the
# controller fell behind; they run last, one at a time. The flight-stacks page flies Betaflight.
ALONE_PAGES = ("flight-stacks",)
FOLDER_MARKERS = {
    "integration": "integration",
    "fleet": "integration",
    "examples": "integration",
    "interop": "interop",
    "docker": "docker",
    "docs": "docs",
}


def pytest_collection_modifyitems(config, items):
    for item in items:
        path = Path(item.fspath).resolve().relative_to(TESTS)
        folder = path.parts[0]
        item.add_marker(getattr(pytest.mark, FOLDER_MARKERS.get(folder, "unit")))
        if folder != "docs":  # a file's tests share a worker (its fixtures, its fixed ports); pages spread
            item.add_marker(pytest.mark.xdist_group(path.as_posix()))
        elif any(f"[{page}]" in item.name for page in ALONE_PAGES):
            item.add_marker(pytest.mark.alone)
        if item.get_closest_marker("alone"):
            item.add_marker(pytest.mark.serial)


@pytest.fixture(scope="session")
def paper():
    return load_params("paper-attitude")
