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


@pytest.hookimpl(trylast=True)
def pytest_unconfigure(config: pytest.Config) -> None:
    """End the test process without the interpreter's finalisation, keeping pytest's exit status.

    Once, under load, a run whose every test had passed and whose summary was printed then died of
    a segmentation fault in finalisation, where the native libraries the suite loads (Ray, torch,
    numba, MuJoCo, pygame, TorchRL) tear down their threads: exit code 139 for a passing run. The
    outcome is settled by now (the summary and the exit status are pytest's), so nothing a test
    checks is skipped; what is skipped is the libraries' own teardown at exit.
    """
    status = getattr(config, "cfr_exit_status", None)
    if status is None or os.environ.get("CFR_GYM_TEST_FULL_FINALISATION"):
        return
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(int(status))


def pytest_sessionfinish(session: pytest.Session, exitstatus: int) -> None:
    session.config.cfr_exit_status = exitstatus  # type: ignore[attr-defined]
