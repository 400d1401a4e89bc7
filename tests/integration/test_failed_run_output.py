"""A failed run prints its one line and nothing else (issue 17, item 14).

Controller options at the float limits make the interpreted kernels overflow (numpy would
warn before the failure line) and the compiled ones diverge silently; either way stderr is
the one ``auv-cosim: run failed: ...`` line (exit 1), or a one-line refusal (exit 2).
"""

from __future__ import annotations

import os
import random
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
BASE = "\n".join(line for line in (ROOT / "results" / "scenarios" /
                                    "triangle_adaptive.toml").read_text().splitlines()
                 if not line.startswith(("[controller.options]", "gamma_w")))
OPTIONS = [("lam", 3.8e240), ("lam", 1e200), ("gamma_w", 1e300), ("gamma_w", 1e150)]


@pytest.mark.parametrize("jit", ["never", "always"])
@pytest.mark.parametrize("seed", range(2))
def test_a_diverging_controller_fails_in_one_line(tmp_path: Path, jit: str, seed: int) -> None:
    rng = random.Random(seed)
    picks = dict(rng.sample(OPTIONS, 2)) if seed else {"lam": 3.8e240}
    path = tmp_path / "s.toml"
    path.write_text(BASE + "\n[controller.options]\n"
                    + "".join(f"{k} = {v!r}\n" for k, v in picks.items()))
    r = subprocess.run([sys.executable, "-m", "cosim.cli", "run", str(path), "--duration", "5"],
                       capture_output=True, text=True, timeout=300,
                       env=dict(os.environ, PYTHONPATH=str(ROOT), AUV_COSIM_JIT=jit))
    lines = r.stderr.strip().splitlines()
    assert r.returncode in (1, 2), (r.returncode, r.stderr)
    assert len(lines) == 1, r.stderr
    assert lines[0].startswith("auv-cosim: run failed: " if r.returncode == 1
                               else "auv-cosim: error: ")
    assert "Warning" not in r.stderr
