import pytest

from drake_dcm.config.load import load_scenario


@pytest.fixture
def comparison():
    """paper_comparison with a shorter settle time and horizon, to keep tests quick."""
    s = load_scenario("paper_comparison")
    s.sim.settle_time = 0.8
    s.mpc.horizon_samples = 50
    return s
