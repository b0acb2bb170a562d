"""The one place for paths: recorded data, figures and the report.

Defaults are ``data/``, ``figures/`` and ``REPLICATION.md`` at the repository
root; ``REPLICATION_ROOT`` moves all three (the tests use a temporary folder).
"""
from __future__ import annotations

import os
from pathlib import Path


def root() -> Path:
    env = os.environ.get("REPLICATION_ROOT")
    return Path(env) if env else Path(__file__).resolve().parents[1]


def data_dir(quick: bool = False) -> Path:
    return root() / "data" / ("quick" if quick else "")


def figures_dir(quick: bool = False) -> Path:
    return root() / "figures" / ("quick" if quick else "")


def report_path(quick: bool = False) -> Path:
    return (root() / "figures" / "quick" / "REPLICATION.md") if quick else root() / "REPLICATION.md"


def checkpoint_dir(quick: bool = False) -> Path:
    """Finished sweep chunks of an interrupted run live here until it completes."""
    return data_dir(quick) / ".partial"
