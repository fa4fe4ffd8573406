import pytest

from sitl_iasmc.params import load_params


@pytest.fixture(scope="session")
def paper():
    return load_params("paper-attitude")
