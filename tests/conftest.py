import pytest

from phev_cosim import load_cycle, load_params


@pytest.fixture(scope="session")
def params():
    return load_params()


@pytest.fixture(scope="session")
def udds():
    return load_cycle("udds")
