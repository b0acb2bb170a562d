"""Hypothesis profiles: ``ci`` (default, keeps ``make test`` short) and ``thorough``.

Select with ``HYPOTHESIS_PROFILE=thorough make test`` (or ``make test-thorough``).
"""
import os

from hypothesis import HealthCheck, settings

settings.register_profile("ci", max_examples=15, deadline=None,
                          suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("thorough", max_examples=300, deadline=None,
                          suppress_health_check=[HealthCheck.too_slow])
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


import shutil

import pytest


def pytest_collection_modifyitems(items):
    """Under ``pytest -n`` (``make test``), every test that reads the quick data runs on
    one worker, so the data are recorded once per session, not once per worker."""
    for item in items:
        if "quick_data" in getattr(item, "fixturenames", ()):
            item.add_marker(pytest.mark.xdist_group("quick_data"))


@pytest.fixture(scope="session")
def quick_data(tmp_path_factory):
    """Every experiment's ``--quick`` logs, recorded once per test session.  Treat it
    as read-only; a module that writes into a root takes :func:`quick_copy`."""
    from replication import experiments
    root = tmp_path_factory.mktemp("quick-data")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("REPLICATION_ROOT", str(root))
        for name in experiments.EXPERIMENTS:
            experiments.ensure(name, quick=True, progress=False)
    return root


@pytest.fixture(scope="session")
def quick_copy(quick_data, tmp_path_factory):
    """``quick_copy(name)``: a fresh root holding a copy of :func:`quick_data`."""
    def copy(name):
        root = tmp_path_factory.mktemp(name)
        shutil.copytree(quick_data, root, dirs_exist_ok=True)
        return root
    return copy
