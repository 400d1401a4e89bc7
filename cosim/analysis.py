"""Metrics of a run: the paper's Table 1 statistics of the position error norm.

The position error is e_p(t) = ‖(x, y, z)_d − (x, y, z)‖ [m] (channel ``/auv/error``, field
``position_error``). Conventions (stated in results/README.md):

- RMS and max over the whole run (every sample, the start included);
- min over t ≥ ``min_from`` (100 s by default, after the initial transient, as in the
  prototype of controller.md §6); a run shorter than that takes the min over its second half.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cosim.channels import ERROR_TOPIC, FNN_TOPIC
from cosim.observer import RunData

__all__ = ["ERROR_TOPIC", "Metrics", "compute_metrics", "position_error"]

MIN_FROM_S = 100.0


@dataclass(frozen=True)
class Metrics:
    """Table 1 statistics of one run.

    Attributes
    ----------
    rms_m, max_m, min_m : float
        RMS and max of the position error norm over the whole run, min over t ≥ min_from [m].
    min_from_s : float
        Start of the window of the min [s].
    duration_s : float
        Simulated time covered by the samples [s].
    n_samples : int
    final_rules : int
        FNN rule count at the last sample (0 for PD).
    """

    rms_m: float
    max_m: float
    min_m: float
    min_from_s: float
    duration_s: float
    n_samples: int
    final_rules: int

    def as_dict(self) -> dict[str, float | int]:
        """Return the metrics as a plain dict."""
        return {
            "rms_m": self.rms_m,
            "max_m": self.max_m,
            "min_m": self.min_m,
            "min_from_s": self.min_from_s,
            "duration_s": self.duration_s,
            "n_samples": self.n_samples,
            "final_rules": self.final_rules,
        }


def position_error(data: RunData) -> np.ndarray:
    """Return the position error norm (n,) [m] of a run."""
    return data.column(ERROR_TOPIC, "position_error")


def compute_metrics(data: RunData, min_from: float = MIN_FROM_S) -> Metrics:
    """Compute the Table 1 statistics of ``data``.

    Parameters
    ----------
    data : RunData
        A live or replayed run with at least one sample.
    min_from : float
        The min is taken over t ≥ t0 + min_from [s]; if the run ends before that, over its
        second half.

    Returns
    -------
    Metrics
    """
    t = np.asarray(data.t, dtype=float)
    if t.size == 0:
        raise ValueError("the run has no samples")
    e = position_error(data)
    t0 = float(t[0])
    start = t0 + min_from
    if t[-1] < start:
        start = t0 + 0.5 * (t[-1] - t0)
    window = e[t >= start]
    try:
        rules = int(data.column(FNN_TOPIC, "n_rules")[-1])
    except KeyError:
        rules = 0
    e_max = float(np.max(e))
    # RMS scaled by the max, so a diverged run (errors ~1e200) gives a finite RMS, not an
    # overflow of e*e
    scale = e_max if 0.0 < e_max < np.inf else 1.0
    with np.errstate(over="ignore", invalid="ignore"):
        rms = scale * float(np.sqrt(np.mean((e / scale) ** 2)))
    return Metrics(
        rms_m=rms,
        max_m=e_max,
        min_m=float(np.min(window)),
        min_from_s=float(start - t0),
        duration_s=float(t[-1] - t0),
        n_samples=int(t.size),
        final_rules=rules,
    )
