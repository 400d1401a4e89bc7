"""What the study tests share: a small base scenario and the environment of a CLI subprocess."""

from __future__ import annotations

import os
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

#: A short rectangle for PD; ``BASE.format(duration=...)``.
BASE = """
name = "base"
duration = {duration}
[trajectory]
kind = "rectangle"
radius = 10.0
[trajectory.geometry]
length = 200.0
width = 100.0
[controller]
kind = "pd"
"""


def env_with_root() -> dict[str, str]:
    """The environment for ``python -m cosim.cli`` from this checkout."""
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    return env
