"""Shared fixtures."""

import pytest

from cfr_gym.model.wheel_loop import pctr_robot


@pytest.fixture(scope="session")
def pctr():
    """The calibrated PCTR parameter set."""
    return pctr_robot()
