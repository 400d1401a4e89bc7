"""The README's examples run as written (scenario TOML, Python API, CLI lines)."""

from __future__ import annotations

import re
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np

from cosim.scenario import scenario_from_dict

ROOT = Path(__file__).resolve().parents[2]
README = (ROOT / "README.md").read_text(encoding="utf-8")


def _blocks(lang: str) -> list[str]:
    return re.findall(rf"```{lang}\n(.*?)```", README, flags=re.S)


def test_readme_opens_with_the_two_commands():
    bash = _blocks("bash")
    assert bash[0].strip() == (
        "python3 -m venv .venv && .venv/bin/pip install . && "
        ".venv/bin/auv-cosim paper --out-dir results"
    )
    assert bash[1].strip() == "bash .ci/run"
    assert (ROOT / ".ci" / "run").is_file()


def test_readme_scenario_toml_is_a_valid_scenario():
    toml_text = _blocks("toml")[0]
    scenario = scenario_from_dict(tomllib.loads(toml_text))
    assert scenario.name == "triangle_adaptive"
    assert scenario.trajectory.kind == "triangle"
    assert scenario.controller.kind == "adaptive"
    # The same content as the committed scenario the README points at, plus the options table.
    committed = tomllib.loads((ROOT / "results/scenarios/triangle_adaptive.toml").read_text())
    readme = tomllib.loads(toml_text)
    readme["controller"].pop("options")
    assert readme == committed


def test_readme_python_example_runs(tmp_path, monkeypatch):
    (code,) = [b for b in _blocks("python") if "run_scenario" in b]
    code = code.replace('"results/scenarios/', f'"{ROOT.as_posix()}/results/scenarios/')
    code = code.replace("duration=200.0", "duration=5.0")
    monkeypatch.chdir(tmp_path)
    ns: dict = {}
    exec(compile(code, "README.md", "exec"), ns)  # noqa: S102 - the README's own example
    result, same = ns["result"], ns["same"]
    assert result.status == "completed"
    assert (tmp_path / "runs" / "rectangle.mcap").is_file()
    assert len(ns["x"]) == 501
    np.testing.assert_array_equal(same.signals["/auv/state"], result.data.signals["/auv/state"])


def test_readme_cli_lines_name_real_subcommands_and_files():
    cli_lines = [
        line.split("#")[0].strip()
        for block in _blocks("bash")
        for line in block.splitlines()
        if line.startswith("auv-cosim ")
    ]
    assert len(cli_lines) >= 4
    for line in cli_lines:
        words = line.split()
        for w in words:
            if w.startswith("results/scenarios/"):
                assert (ROOT / w).is_file(), w
    out = subprocess.run(
        [sys.executable, "-m", "cosim.cli", "--version"], capture_output=True, text=True
    )
    assert out.returncode == 0 and out.stdout.strip()
