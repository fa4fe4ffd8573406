from pathlib import Path

import pytest

from sitl_iasmc.params import load_params

TESTS = Path(__file__).resolve().parent
# A test's marker is its folder's: integration (real processes on loopback, or one whole engine held
# against another: fleet/ flies ~100 flights in both engines and compiles in a fresh cache), interop
# (third-party peers), docker (the image and compose files), docs (the site and its tutorials' commands);
# everything else is a unit test (`make test-fast`).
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
        folder = Path(item.fspath).resolve().relative_to(TESTS).parts[0]
        item.add_marker(getattr(pytest.mark, FOLDER_MARKERS.get(folder, "unit")))


@pytest.fixture(scope="session")
def paper():
    return load_params("paper-attitude")
