"""Fixtures of the controller and mission FMU tests: the installed archives, extracted once, and
instances of either FMI version that are freed at teardown."""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
from fmpy import extract

HERE = Path(__file__).resolve().parent
for folder in (HERE, HERE.parent / "fmu"):  # this harness builds on the plant tests' harness
    if str(folder) not in sys.path:
        sys.path.insert(0, str(folder))

from model_harness import VERSIONS, Model, model_fmu, open_model  # noqa: E402


@pytest.fixture(scope="session")
def extracted(tmp_path_factory: pytest.TempPathFactory) -> Callable[[str, str], Path]:
    """extracted(model, version): the folder of that FMU, extracted once per session."""
    cache: dict[tuple[str, str], Path] = {}

    def get(model: str, version: str) -> Path:
        key = (model, version)
        if key not in cache:
            target = tmp_path_factory.mktemp(f"{model}_{version.replace('.', '')}")
            extract(str(model_fmu(model, version)), unzipdir=str(target))
            cache[key] = target
        return cache[key]

    return get


@pytest.fixture(params=VERSIONS, ids=["fmi2", "fmi3"])
def version(request: pytest.FixtureRequest) -> str:
    return str(request.param)


@pytest.fixture
def make(extracted: Callable[[str, str], Path]) -> Iterator[Callable[..., Model]]:
    """make(model, version, name="m"): an instantiated instance, freed at teardown."""
    made: list[Model] = []

    def factory(model: str, version: str, name: str = "m") -> Model:
        instance = open_model(extracted(model, version), version, name)
        made.append(instance)
        return instance

    yield factory
    for instance in reversed(made):
        instance.free()
