"""Shared fixtures: the FMU under test."""

from __future__ import annotations

from pathlib import Path

import pytest

from cosim import fmu_path


@pytest.fixture(scope="session")
def fmu_file() -> Path:
    """Path of the AUV6DOF.fmu under test (installed copy, or $AUV6DOF_FMU)."""
    return fmu_path()
