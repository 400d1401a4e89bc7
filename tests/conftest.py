"""Shared fixtures (the FMU under test), and how the tests are shared out over pytest-xdist.

``.ci/run`` runs the suite on two workers (``-n 2 --dist loadgroup``). Two rules keep a
worker from doing what the other already does:

- a module's tests stay together on one worker, so a module-scoped fixture (a sanitized
  build, a wine prefix, a study's runs) is made once;
- every module that uses the session's native build of ``fmu_src`` (``test_build``: the
  FMU, ctest's tests, the harnesses, the nested Windows build; a few minutes) goes to the
  same worker, which builds it once.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from cosim import fmu_path

#: the session fixtures too costly to make on both workers
_SHARED_BUILDS = ("test_build",)


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Group the tests for ``--dist loadgroup`` (without xdist the marks do nothing)."""
    def module(item: pytest.Item) -> str:
        return item.nodeid.split("::")[0]

    native = {module(item) for item in items
              if any(name in getattr(item, "fixturenames", ()) for name in _SHARED_BUILDS)}
    for item in items:
        group = "native_build" if module(item) in native else module(item)
        item.add_marker(pytest.mark.xdist_group(group))


@pytest.fixture(scope="session")
def fmu_file() -> Path:
    """Path of the AUV6DOF.fmu under test (installed copy, or $AUV6DOF_FMU)."""
    return fmu_path()
