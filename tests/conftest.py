"""Shared fixtures.

``CFR_GYM_TEST_PLUGIN_TASKS=1`` registers the out-of-tree beacon task (``tests/tasks/plugins/beacon_task.py``)
before the test modules are collected, so the checks over every registered id take it too
(``tests/tasks/test_task_plugin.py`` runs them that way).
"""

import os
import sys
from pathlib import Path

import pytest

from cfr_gym.model.wheel_loop import pctr_robot

if os.environ.get("CFR_GYM_TEST_PLUGIN_TASKS"):
    sys.path.insert(0, str(Path(__file__).parent / "tasks" / "plugins"))
    import beacon_task

    beacon_task.register()


@pytest.fixture(scope="session")
def pctr():
    """The calibrated PCTR parameter set."""
    return pctr_robot()
