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
    one worker, so the data are recorded once per session, not once per worker; so do
    those that read a module's ``quick_root`` (in ``test_experiments``, the quick data
    written by the command line in another process: spread over workers, each worker
    recorded it again, 18 s each)."""
    for item in items:
        if {"quick_data", "quick_root"} & set(getattr(item, "fixturenames", ())):
            item.add_marker(pytest.mark.xdist_group("quick_data"))


@pytest.fixture(scope="session")
def quick_data(tmp_path_factory):
    """Every experiment's ``--quick`` logs, brought up to date once per test session.
    The root starts from the checkout's ``data/quick/`` (``make setup`` records it), so
    ``ensure`` reuses each log whose keys match the code and recomputes the others, as
    ``replication data`` would.  Treat it as read-only; a module that writes into a
    root takes :func:`quick_copy`."""
    from replication import experiments, paths
    root = tmp_path_factory.mktemp("quick-data")
    recorded = paths.data_dir(quick=True)
    if recorded.is_dir():
        (root / "data" / "quick").mkdir(parents=True)
        for log in recorded.glob("*.mcap"):   # logs only: no partial checkpoints
            if log.is_file() and not log.is_symlink():
                shutil.copy2(log, root / "data" / "quick" / log.name)
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("REPLICATION_ROOT", str(root))
        for name in experiments._in_dependency_order(list(experiments.EXPERIMENTS)):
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


class _Fifo:
    """A FIFO in the test's folder and a watchdog: every 50 ms it tries to open the write
    end without blocking, which succeeds only while a reader waits on the FIFO.  It then
    records that a reader blocked and closes the write end, so the reader sees the end of
    the file and the test fails instead of hanging."""

    def __init__(self, path):
        import threading
        os.mkfifo(path)
        self.path, self.blocked = path, False
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._watch, daemon=True)
        self._thread.start()

    def _watch(self):
        while not self._stop.wait(0.05):
            try:
                fd = os.open(self.path, os.O_WRONLY | os.O_NONBLOCK)
            except OSError:  # ENXIO: no reader waits
                continue
            self.blocked = True
            os.close(fd)

    def close(self):
        self._stop.set()
        self._thread.join()


@pytest.fixture
def fifo(tmp_path):
    """A FIFO named ``pipe.mcap`` under ``tmp_path`` (never a device of the system); its
    ``blocked`` is True if anything opened it for reading."""
    f = _Fifo(tmp_path / "pipe.mcap")
    yield f
    f.close()
