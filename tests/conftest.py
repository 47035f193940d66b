"""Shared pytest setup: the reference SafeLife harness and the v1.0 level files.

* Tests marked ``@pytest.mark.reference`` are skipped automatically when the reference
  venv (``$SAFELIFE_REF`` or ``<repo>/.ref``) is missing.
* Fixtures: ``levels_dir`` (v1.0 archives, skips when missing), ``reference`` (the
  :func:`run_reference` callable, skips when missing), ``puzzles_dir``.
* Helpers for test modules live in ``tests/reference.py``; this file puts ``tests/``
  on ``sys.path`` so that test modules can ``import reference`` whatever the rootdir.
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

_TESTS = Path(__file__).resolve().parent
for _p in (str(_TESTS.parent), str(_TESTS)):  # the repo (uninstalled package) and tests/
    if _p not in sys.path:
        sys.path.insert(0, _p)

import reference as _harness  # noqa: E402


def reference_harness():
    """The ``tests/reference.py`` module."""
    return _harness


def pytest_collection_modifyitems(config, items):
    harness = reference_harness()
    if harness.HAVE_REFERENCE:
        return
    skip = pytest.mark.skip(
        reason="reference SafeLife 1.2.2 venv not found (.ref or $SAFELIFE_REF)"
    )
    for item in items:
        if "reference" in item.keywords:
            item.add_marker(skip)


@pytest.fixture(scope="session")
def levels_dir() -> Path:
    path = reference_harness().find_levels_dir()
    if path is None:
        pytest.skip("SafeLife v1.0 levels not found ($SAFELIFE_LEVELS or ../shared/levels)")
    return path


@pytest.fixture(scope="session")
def reference():
    harness = reference_harness()
    if not harness.HAVE_REFERENCE:
        pytest.skip("reference SafeLife 1.2.2 venv not found (.ref or $SAFELIFE_REF)")
    return harness.run_reference


@pytest.fixture(scope="session")
def puzzles_dir() -> Path:
    path = reference_harness().reference_puzzles_dir()
    if path is None:
        pytest.skip("reference SafeLife puzzle levels not found")
    return path
