"""The open-loop scenario shared by the importer comparisons (libcosim, Ecos, fmpy)."""

from __future__ import annotations

import math

import numpy as np
from fmi_harness import ETA0, NU0
from reference_model import VehicleParameters

STEP_NS = 50_000_000
N_STEPS = 200


def scenario() -> tuple[dict[str, float | bool], list[list[float]]]:
    """Changed vehicle, eta0/nu0 and 200 steps of [tau (6), current speed, direction]."""
    params = VehicleParameters().with_(munk=True, W=53700.0, r_g=[0.03, -0.02, 0.061])
    values = dict(params.fmi_values())
    values.update(zip(ETA0, [5.0, -3.0, 4.0, 0.0, 0.05, 3.0], strict=True))
    values.update(zip(NU0, [1.2, 0.0, 0.0, 0.0, 0.0, 0.05], strict=True))
    rng = np.random.default_rng(21)
    steps = []
    tau = np.zeros(6)
    for k in range(N_STEPS):
        if k % 20 == 0:
            tau = np.array([300, 0, 0, 0, 0, 1500.0]) + np.array(
                [100, 200, 200, 80, 250, 400.0]) * rng.standard_normal(6)
        t = k * STEP_NS / 1e9
        steps.append([*tau, 0.26 + 0.05 * math.sin(0.05 * t),
                      math.radians(50 + 10 * math.sin(0.05 * t))])
    return values, steps
