import pytest

from pillarflow.fitting import synthetic_flow, synthetic_stopping


@pytest.fixture(scope="session")
def stopping_data():
    return synthetic_stopping(seed=0)


@pytest.fixture(scope="session")
def flow_data():
    return synthetic_flow(seed=0)
