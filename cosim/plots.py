"""Figures (matplotlib, Agg backend, PNG): a run, the paper's Figs. 2–5, rules, a study's RMS.

The run figures take :class:`cosim.observer.RunData` (a live run, a decimated copy, or a
recording read back), so they come out the same from any of them; a study's figure takes
its result rows.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from cosim.channels import CONTROL_TOPIC, ERROR_TOPIC, FNN_TOPIC, REFERENCE_TOPIC, STATE_TOPIC
from cosim.observer import RunData

__all__ = ["plot_paper_figure", "plot_rules", "plot_run", "plot_study"]

_LABELS = {"pd": "PD", "adaptive": "adaptive (FNN)", "adaptive_no_learning": "adaptive, γ_w = 0",
           "adaptive_tuned": "adaptive, γ_w = 1e4"}
_COLORS = {"pd": "tab:red", "adaptive": "tab:blue", "adaptive_no_learning": "tab:orange",
           "adaptive_tuned": "tab:green"}


def _plt():  # noqa: ANN202 - matplotlib's pyplot module
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _col(d: RunData, topic: str, name: str) -> np.ndarray:
    return d.column(topic, name)


def _ne(ax, runs: Mapping[str, RunData], path_ned: np.ndarray | None) -> None:  # noqa: ANN001
    first = next(iter(runs.values()))
    ax.plot(_col(first, REFERENCE_TOPIC, "y_d"), _col(first, REFERENCE_TOPIC, "x_d"),
            "k--", lw=1.0, label="desired")
    for key, d in runs.items():
        ax.plot(_col(d, STATE_TOPIC, "y"), _col(d, STATE_TOPIC, "x"), lw=0.9,
                color=_COLORS.get(key), label=_LABELS.get(key, key))
    ax.set_xlabel("east y [m]")
    ax.set_ylabel("north x [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(fontsize=7)


def _depth_east(ax, runs: Mapping[str, RunData]) -> None:  # noqa: ANN001
    first = next(iter(runs.values()))
    ax.plot(_col(first, REFERENCE_TOPIC, "y_d"), _col(first, REFERENCE_TOPIC, "z_d"),
            "k--", lw=1.0, label="desired")
    for key, d in runs.items():
        ax.plot(_col(d, STATE_TOPIC, "y"), _col(d, STATE_TOPIC, "z"), lw=0.9,
                color=_COLORS.get(key), label=_LABELS.get(key, key))
    ax.invert_yaxis()
    ax.set_xlabel("east y [m]")
    ax.set_ylabel("depth z [m]")
    ax.legend(fontsize=7)


def _errors(ax, runs: Mapping[str, RunData]) -> None:  # noqa: ANN001
    for key, d in runs.items():
        ax.semilogy(d.t, np.maximum(_col(d, ERROR_TOPIC, "position_error"), 1e-4), lw=0.8,
                    color=_COLORS.get(key), label=_LABELS.get(key, key))
    ax.set_xlabel("t [s]")
    ax.set_ylabel("position error ‖p_d − p‖ [m]")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)


def _tau_vs_fhat(ax, d: RunData, dof: str, unit: str) -> None:  # noqa: ANN001
    ax.plot(d.t, _col(d, CONTROL_TOPIC, f"tau_{dof}"), lw=0.8, label=f"τ_{dof} (controller)")
    ax.plot(d.t, _col(d, CONTROL_TOPIC, f"f_hat_{dof}"), lw=0.8, label=f"f̂_{dof} (FNN)")
    ax.set_xlabel("t [s]")
    ax.set_ylabel(f"{dof} [{unit}]")
    ax.legend(fontsize=7)


def plot_run(data: RunData, png: Path) -> None:
    """Write a four-panel figure of one run: path, error, τ vs f̂ (sway), rule count."""
    plt = _plt()
    fig, axs = plt.subplots(2, 2, figsize=(11, 8))
    kind = data.metadata.get("run", {}).get("controller", "run")
    _ne(axs[0, 0], {kind: data}, None)
    _errors(axs[0, 1], {kind: data})
    _tau_vs_fhat(axs[1, 0], data, "Y", "N")
    axs[1, 1].plot(data.t, _col(data, FNN_TOPIC, "n_rules"), lw=0.9)
    axs[1, 1].set_xlabel("t [s]")
    axs[1, 1].set_ylabel("FNN rules")
    name = data.metadata.get("scenario", {}).get("name", "")
    fig.suptitle(f"{name} ({data.status})")
    fig.tight_layout()
    png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(png, dpi=110)
    plt.close(fig)


def plot_paper_figure(trajectory: str, runs: Mapping[str, RunData], png: Path,
                      title: str = "") -> None:
    """Write the paper-style figure of one path: trajectories, tracking errors, τ vs f̂.

    Parameters
    ----------
    trajectory : str
        Path kind; "3d" adds the depth-east projection (the paper's Fig. 5).
    runs : mapping of str to RunData
        Controller key ("pd", "adaptive", ...) to its run.
    png : Path
        Output file.
    title : str
        Figure title (default: the trajectory).
    """
    plt = _plt()
    three_d = trajectory == "3d"
    fig, axs = plt.subplots(2, 3 if three_d else 2, figsize=(15 if three_d else 11, 8))
    axs = axs.ravel()
    _ne(axs[0], runs, None)
    axs[0].set_title("(a) north-east")
    i = 1
    if three_d:
        _depth_east(axs[1], runs)
        axs[1].set_title("(b) depth-east")
        i = 2
    _errors(axs[i], runs)
    axs[i].set_title("tracking error")
    ad = runs.get("adaptive")
    if ad is not None:
        _tau_vs_fhat(axs[i + 1], ad, "Y", "N")
        axs[i + 1].set_title("adaptive: controller vs FNN output (sway)")
        _tau_vs_fhat(axs[i + 2], ad, "N", "N·m")
        axs[i + 2].set_title("adaptive: controller vs FNN output (yaw)")
    for ax in axs[i + 3:]:
        ax.set_visible(False)
    fig.suptitle(title or trajectory)
    fig.tight_layout()
    png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(png, dpi=110)
    plt.close(fig)


def plot_rules(runs: Mapping[str, RunData], png: Path) -> None:
    """Write the FNN rule count over time of several runs (label → RunData)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(8, 4.5))
    for i, (label, d) in enumerate(runs.items()):
        style = "--" if "tuned" in label else "-"
        ax.step(d.t, _col(d, FNN_TOPIC, "n_rules"), style, where="post",
                lw=1.2 if style == "-" else 2.0, color=f"C{i % 4}", label=label,
                alpha=1.0 if style == "-" else 0.6)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("FNN rules")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(png, dpi=110)
    plt.close(fig)


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


#: Panels a row of a study's figure (:func:`plot_study`).
STUDY_PANELS_PER_ROW = 4


def plot_study(study: Any, rows: Sequence[Mapping[str, Any]], path: Path) -> bool:
    """Plot a study's RMS error against each numeric swept column; False if there is none.

    ``study`` is a :class:`cosim.study.Study` (its ``name``, ``columns``, ``vary_base``).

    One panel per numeric column (``draw`` excepted), one line per combination of the text
    columns (e.g. the controller). A ``[[vary]]`` column is plotted over the runs whose
    other ``[[vary]]`` columns are at their base value (a one-at-a-time curve through the
    base point); other numeric columns are scattered over every run.
    """
    ok = [r for r in rows if r["status"] == "completed" and _is_number(r["rms_m"])]
    numeric = [c for c in study.columns if c != "draw" and ok
               and all(_is_number(r.get(c)) for r in ok)]
    if not numeric:
        return False
    text_cols = [c for c in study.columns if c not in numeric and c != "draw"]
    groups = sorted({tuple(str(r.get(c)) for c in text_cols) for r in ok})
    plt = _plt()
    # a grid of at most STUDY_PANELS_PER_ROW panels a row, one shared RMS axis: a random
    # study has a column per drawn number (the Monte Carlo study 21), which in one row would
    # be a strip too wide to read
    cols = min(len(numeric), STUDY_PANELS_PER_ROW)
    n_rows = -(-len(numeric) // cols)
    # margins in inches (tight_layout would draw the whole figure once more just to find them)
    width, height = 3.6 * cols + 0.3, 3.0 * n_rows + 0.6
    fig, axes = plt.subplots(n_rows, cols, figsize=(width, height), squeeze=False, sharey=True,
                             gridspec_kw={"left": 0.75 / width, "right": 1 - 0.15 / width,
                                          "bottom": 0.55 / height, "top": 1 - 0.45 / height,
                                          "wspace": 0.08, "hspace": 0.5})
    flat = list(axes.flat)
    for ax, col in zip(flat, numeric, strict=False):
        for g in groups:
            sel = [r for r in ok if tuple(str(r.get(c)) for c in text_cols) == g]
            label = ", ".join(g) if g else "runs"
            if col in study.vary_base:
                sel = [r for r in sel if all(r.get(c) == b for c, b in study.vary_base.items()
                                             if c != col)]
                sel.sort(key=lambda r: r[col])
                ax.plot([r[col] for r in sel], [r["rms_m"] for r in sel], "o-", label=label)
            else:
                ax.plot([r[col] for r in sel], [r["rms_m"] for r in sel], "o", ms=3,
                        label=label)
        ax.set_xlabel(col, fontsize=8)
        ax.tick_params(labelsize=7)
        ax.set_yscale("log")
        ax.grid(True, which="major", alpha=0.3)
    for ax in flat[len(numeric):]:
        ax.set_visible(False)
    for row in axes:
        row[0].set_ylabel("RMS position error [m]", fontsize=8)
    flat[0].legend(fontsize=7)
    fig.suptitle(f"study {study.name}: RMS error ‖p_d − p‖ per run", y=1 - 0.1 / height,
                 va="top")
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return True
