"""Reproduce the paper's Table 1: one study of runs on Dask, tables, figures, regression file.

``auv-cosim paper --out-dir results`` runs

- the main table: triangle, rectangle, comb, 3d with rounded corners (50 m arcs), PD and
  adaptive (8 runs);
- the same 8 runs with sharp corners;
- ablation rows on the rounded paths: the adaptive controller with learning off
  (γ_w = 0: PD plus the robust term) and with a tuned γ_w = 1e4 (controller.md §6);

all at 4 kn in the paper's current (0.5 + 0.1 sin(0.01 t) kn towards 50 + 10 sin(0.01 t)°),
h = 0.01 s, starting on the path at cruise, for the trajectory's full duration. It writes
``table1.csv``, ``table1.md``, ``fig_<path>[_sharp].png``, ``rules.png``,
``regression.json`` (120 s of each main run on quarter-size paths, recomputed by the
regression test),
``scenarios/*.toml`` (the 8 main scenarios) and the MCAP recordings under ``runs/``
(``record``: "all", "main" = the main and sharp-corner tables' runs, or "none").
The runs go through :func:`cosim.study.run_many` on a Dask LocalCluster, like every study.

Metrics: position error norm; RMS and max over the whole run, min over t ≥ 100 s
(:mod:`cosim.analysis`).
"""

from __future__ import annotations

import csv
import json
import shutil
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from cosim.scenario import (
    ControllerSpec,
    CurrentSpec,
    Scenario,
    TrajectorySpec,
    scenario_to_toml,
)

__all__ = [
    "PAPER_TABLE1",
    "PaperRun",
    "paper_runs",
    "paper_scenarios",
    "paper_tasks",
    "regression_scenarios",
    "run_paper",
]

#: The paper's Table 1 [m]: trajectory -> {(controller, stat): value}.
PAPER_TABLE1: dict[str, dict[tuple[str, str], float]] = {
    traj: {
        ("pd", "rms"): v[0], ("adaptive", "rms"): v[1],
        ("pd", "max"): v[2], ("adaptive", "max"): v[3],
        ("pd", "min"): v[4], ("adaptive", "min"): v[5],
    }
    for traj, v in {
        "triangle": (16.11, 5.44, 37.13, 16.26, 0.55, 0.06),
        "rectangle": (10.47, 2.26, 27.61, 13.75, 0.51, 0.02),
        "comb": (6.25, 1.31, 25.45, 10.56, 0.42, 0.03),
        "3d": (17.63, 4.87, 36.32, 15.71, 0.53, 0.05),
    }.items()
}
#: The paper's four paths, in the order of its Table 1.
TRAJECTORIES = tuple(PAPER_TABLE1)

#: Path sizes [m] of the paper runs (the paper does not give its own; controller.md §6).
GEOMETRY: dict[str, dict[str, float]] = {
    "triangle": {"side": 600.0},
    "rectangle": {"length": 800.0, "width": 400.0},
    "comb": {"legs": 5, "leg_length": 500.0, "spacing": 100.0},
    "3d": {"length": 800.0, "width": 400.0, "depth_max": 50.0},
}

#: Controller variants: key -> (kind, options).
CONTROLLERS: dict[str, tuple[str, dict[str, Any]]] = {
    "pd": ("pd", {}),
    "adaptive": ("adaptive", {}),
    "adaptive_no_learning": ("adaptive", {"gamma_w": 0.0}),
    "adaptive_tuned": ("adaptive", {"gamma_w": 1e4}),
}

#: Sensitivity runs (rounded corners, written to sensitivity.csv / .md, not to Table 1):
#: name -> (trajectory, options of the adaptive controller, what it probes).
SENSITIVITY: dict[str, tuple[str, dict[str, Any], str]] = {
    "triangle_eta_inputs": ("triangle", {"inputs": "eta"},
                            "FNN input set with eta (x, y, z, phi, theta, wrapped psi)"),
    "comb_eta_inputs": ("comb", {"inputs": "eta"},
                        "FNN input set with eta on the path that covers the most area"),
    "triangle_k_md_0.2": ("triangle", {"k_md": 0.2}, "coarser distance criterion"),
    "triangle_k_md_0.04": ("triangle", {"k_md": 0.04}, "finer distance criterion"),
    "triangle_k_e_2000": ("triangle", {"k_e": 2000.0},
                          "error criterion above rho = 1500 N (the paper's 100 N is below)"),
}

QUICK_DURATION_S = 120.0
REGRESSION_DURATION_S = 120.0
DECIMATE = 20  # samples kept for figures: every 20th (0.2 s at h = 0.01 s)


@dataclass(frozen=True)
class PaperRun:
    """One row of the experiment: a path, corner handling, controller variant, scenario."""

    trajectory: str
    corners: str
    controller: str
    scenario: Scenario

    @property
    def key(self) -> str:
        """Run name, e.g. ``triangle_rounded_adaptive``."""
        return self.scenario.name


def make_scenario(trajectory: str, corners: str, controller: str,
                  duration: float | None = None) -> Scenario:
    """Return the paper scenario of one path × corners × controller variant."""
    kind, options = CONTROLLERS[controller]
    name = f"{trajectory}_{controller}" if corners == "rounded" else (
        f"{trajectory}_{corners}_{controller}")
    return Scenario(
        name=name,
        trajectory=TrajectorySpec(kind=trajectory, corners=corners,  # 50 m arcs: the default
                                  geometry=dict(GEOMETRY[trajectory])),
        current=CurrentSpec(model="paper"),
        controller=ControllerSpec(kind=kind, options=dict(options)),
        duration=duration,
        h=0.01,
    )


def paper_scenarios() -> list[Scenario]:
    """Return the 8 main scenarios (rounded corners, PD and adaptive), as in results/scenarios."""
    return [make_scenario(t, "rounded", c) for t in TRAJECTORIES for c in ("pd", "adaptive")]


#: Quarter-size paths of the regression runs, so that 120 s cross corners and depth changes.
REGRESSION_GEOMETRY: dict[str, dict[str, float]] = {
    "triangle": {"side": 150.0},
    "rectangle": {"length": 200.0, "width": 100.0},
    "comb": {"legs": 5, "leg_length": 125.0, "spacing": 25.0},
    "3d": {"length": 200.0, "width": 100.0, "depth_max": 20.0, "vertical_radius": 100.0},
}
REGRESSION_RADIUS = 10.0


def regression_scenarios() -> list[Scenario]:
    """Return the shortened runs of ``results/regression.json``.

    Each main path × (pd, adaptive) on a quarter-size copy of the path (corner radius 10 m)
    for 120 s, so that every run crosses corners (and, for 3d, a depth change) and the
    adaptive runs grow several rules.
    """
    out = []
    for s in paper_scenarios():
        traj = s.trajectory
        small = TrajectorySpec(kind=traj.kind, corners=traj.corners, radius=REGRESSION_RADIUS,
                               speed=traj.speed, geometry=dict(REGRESSION_GEOMETRY[traj.kind]))
        out.append(s.replace(trajectory=small, duration=REGRESSION_DURATION_S))
    return out


def sensitivity_scenarios(*, quick: bool = False) -> list[Scenario]:
    """Return the sensitivity runs (adaptive controller, rounded corners, changed options)."""
    out = []
    for name, (traj, options, _) in SENSITIVITY.items():
        base = make_scenario(traj, "rounded", "adaptive",
                             QUICK_DURATION_S if quick else None)
        out.append(base.replace(name=f"sensitivity_{name}",
                                controller=ControllerSpec(kind="adaptive", options=options)))
    return out


def paper_runs(*, quick: bool = False, main_only: bool = False) -> list[PaperRun]:
    """Return every run of the experiment, the main 8 first."""
    duration = QUICK_DURATION_S if quick else None
    rows = [("rounded", c) for c in ("pd", "adaptive")]
    if not main_only:
        rows += [("sharp", c) for c in ("pd", "adaptive")]
        rows += [("rounded", c) for c in ("adaptive_no_learning", "adaptive_tuned")]
    return [
        PaperRun(t, corners, c, make_scenario(t, corners, c, duration))
        for corners, c in rows
        for t in TRAJECTORIES
    ]


# -- writing results ----------------------------------------------------------------------


def _fmt(v: float | None, digits: int = 2) -> str:
    return "" if v is None else f"{v:.{digits}f}"


def _write_csv(path: Path, runs: list[PaperRun], res: dict[str, dict[str, Any]]) -> None:
    cols = ["trajectory", "corners", "controller", "rms_m", "max_m", "min_m",
            "paper_rms_m", "paper_max_m", "paper_min_m"]
    with path.open("w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(cols)
        for r in runs:
            m = res[r.key]["metrics"]
            paper = PAPER_TABLE1[r.trajectory] if r.corners == "rounded" and r.controller in (
                "pd", "adaptive") else None
            row = [r.trajectory, r.corners, r.controller,
                   f"{m['rms_m']:.6g}", f"{m['max_m']:.6g}", f"{m['min_m']:.6g}"]
            row += [f"{paper[(r.controller, s)]:g}" if paper else "" for s in ("rms", "max", "min")]
            w.writerow(row)


def _write_md(path: Path, runs: list[PaperRun], res: dict[str, dict[str, Any]],
              quick: bool) -> None:
    def m(traj: str, corners: str, ctrl: str) -> dict[str, float] | None:
        for r in runs:
            if (r.trajectory, r.corners, r.controller) == (traj, corners, ctrl):
                return res[r.key]["metrics"]
        return None

    lines = ["# Table 1: position error norm ‖p_d − p‖ [m]", ""]
    if quick:
        lines += [f"**Quick mode: every run lasts {QUICK_DURATION_S:g} s; these are not the "
                  "paper-length results.**", ""]
    lines += [
        "Generated by `auv-cosim paper`; do not edit. RMS and max over the whole run, min over "
        "t ≥ 100 s. Ours: default vehicle (NPS AUV II), h = 0.01 s, 4 kn, the paper's current, "
        "starting on the path at cruise. Paper: its Table 1 (vehicle, path sizes and step "
        "unknown).",
        "",
    ]
    for corners in ("rounded", "sharp"):
        if m("triangle", corners, "pd") is None:
            continue
        title = ("Main table: rounded corners (50 m arcs)" if corners == "rounded"
                 else "Sharp corners (the velocity reference jumps at the waypoints)")
        lines += [f"## {title}", "",
                  "| trajectory | RMS PD | RMS adaptive | PD/adaptive | paper RMS PD | "
                  "paper RMS adaptive | paper ratio | max PD | max adaptive | paper max PD | "
                  "paper max adaptive | min PD | min adaptive | paper min PD | "
                  "paper min adaptive |",
                  "|---|" + "---:|" * 14]
        for traj in TRAJECTORIES:
            pd, ad = m(traj, corners, "pd"), m(traj, corners, "adaptive")
            if pd is None or ad is None:
                continue
            p = PAPER_TABLE1[traj]
            lines.append(
                f"| {traj} | {_fmt(pd['rms_m'], 3)} | {_fmt(ad['rms_m'], 3)} | "
                f"{pd['rms_m'] / ad['rms_m']:.2f} | {p[('pd', 'rms')]:.2f} | "
                f"{p[('adaptive', 'rms')]:.2f} | {p[('pd', 'rms')] / p[('adaptive', 'rms')]:.2f} | "
                f"{_fmt(pd['max_m'], 3)} | {_fmt(ad['max_m'], 3)} | {p[('pd', 'max')]:.2f} | "
                f"{p[('adaptive', 'max')]:.2f} | {_fmt(pd['min_m'], 4)} | {_fmt(ad['min_m'], 4)} | "
                f"{p[('pd', 'min')]:.2f} | {p[('adaptive', 'min')]:.2f} |"
            )
        lines.append("")
    if m("triangle", "rounded", "adaptive_no_learning") is not None:
        lines += ["## Ablation (rounded corners): RMS [m] and ratio PD/variant", "",
                  "| trajectory | PD | γ_w = 0 (no learning) | ratio | γ_w = 1000 (paper) | ratio "
                  "| γ_w = 1e4 (tuned) | ratio | rules γ_w = 1000 | rules γ_w = 1e4 |",
                  "|---|" + "---:|" * 9]
        for traj in TRAJECTORIES:
            pd = m(traj, "rounded", "pd")
            nl = m(traj, "rounded", "adaptive_no_learning")
            ad = m(traj, "rounded", "adaptive")
            tu = m(traj, "rounded", "adaptive_tuned")
            if None in (pd, nl, ad, tu):
                continue
            assert pd and nl and ad and tu
            lines.append(
                f"| {traj} | {pd['rms_m']:.3f} | {nl['rms_m']:.3f} | "
                f"{pd['rms_m'] / nl['rms_m']:.2f} | {ad['rms_m']:.3f} | "
                f"{pd['rms_m'] / ad['rms_m']:.2f} | {tu['rms_m']:.3f} | "
                f"{pd['rms_m'] / tu['rms_m']:.2f} | {ad['final_rules']} | {tu['final_rules']} |"
            )
        lines.append("")
    lines += ["## Runs", "", "| run | status | simulated [s] | samples | FNN rules at the end |",
              "|---|---|---:|---:|---:|"]
    for r in runs:
        x = res[r.key]
        lines.append(f"| {r.key} | {x['status']} | {x['metrics']['duration_s']:.1f} | "
                     f"{x['metrics']['n_samples']} | {x['metrics']['final_rules']} |")
    path.write_text("\n".join(lines) + "\n")


def _write_figures(out_dir: Path, runs: list[PaperRun], res: dict[str, dict[str, Any]]) -> None:
    from cosim.plots import plot_paper_figure, plot_rules

    for corners in ("rounded", "sharp"):
        for traj in TRAJECTORIES:
            group = {r.controller: res[r.key]["data"] for r in runs
                     if r.trajectory == traj and r.corners == corners
                     and r.controller in ("pd", "adaptive") and res[r.key]["data"] is not None}
            if len(group) < 2:
                continue
            suffix = "" if corners == "rounded" else "_sharp"
            plot_paper_figure(traj, group, out_dir / f"fig_{traj}{suffix}.png",
                              title=f"{traj}, {corners} corners")
    rules = {f"{r.trajectory} {r.corners} {r.controller}": res[r.key]["data"] for r in runs
             if r.controller in ("adaptive", "adaptive_tuned") and r.corners == "rounded"
             and res[r.key]["data"] is not None}
    if rules:
        plot_rules(rules, out_dir / "rules.png")


def _write_sensitivity(out_dir: Path, main: dict[str, dict[str, Any]],
                       sens: dict[str, dict[str, Any]], quick: bool) -> None:
    rows = []
    for name, (traj, options, what) in SENSITIVITY.items():
        m = sens[f"sensitivity_{name}"]["metrics"]
        pd = main[f"{traj}_pd"]["metrics"]
        ad = main[f"{traj}_adaptive"]["metrics"]
        opts = ", ".join(f"{k} = {v}" for k, v in options.items())
        rows.append((traj, name, opts, what, m, pd, ad))
    with (out_dir / "sensitivity.csv").open("w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(["trajectory", "variant", "options", "rms_m", "max_m", "min_m", "final_rules",
                    "pd_rms_m", "adaptive_rms_m", "adaptive_final_rules"])
        for traj, name, opts, _, m, pd, ad in rows:
            w.writerow([traj, name, opts, f"{m['rms_m']:.6g}", f"{m['max_m']:.6g}",
                        f"{m['min_m']:.6g}", m["final_rules"], f"{pd['rms_m']:.6g}",
                        f"{ad['rms_m']:.6g}", ad["final_rules"]])
    lines = ["# Sensitivity of the adaptive controller (rounded corners)", ""]
    if quick:
        lines += [f"**Quick mode: {QUICK_DURATION_S:g} s runs.**", ""]
    lines += ["Generated by `auv-cosim paper`; do not edit. Each row changes one option of the "
              "paper-setting adaptive controller; RMS [m] of the position error, whole run.",
              "", "| trajectory | options | probes | RMS | PD/variant | rules | RMS default | "
              "rules default |", "|---|---|---|---:|---:|---:|---:|---:|"]
    for traj, _, opts, what, m, pd, ad in rows:
        lines.append(f"| {traj} | {opts} | {what} | {m['rms_m']:.3f} | "
                     f"{pd['rms_m'] / m['rms_m']:.2f} | {m['final_rules']} | {ad['rms_m']:.3f} | "
                     f"{ad['final_rules']} |")
    (out_dir / "sensitivity.md").write_text("\n".join(lines) + "\n")


def regression_record(results: list[dict[str, Any]]) -> dict[str, Any]:
    """Return the content of ``regression.json`` from the regression runs' results."""
    return {
        "description": "120 s of each main paper run (rounded corners, pd and adaptive) on "
                       "quarter-size paths with 10 m corner arcs; recomputed by "
                       "tests/regression. Generated by `auv-cosim paper`.",
        "duration_s": REGRESSION_DURATION_S,
        "runs": {
            r["name"]: {k: r["metrics"][k] for k in ("rms_m", "max_m", "min_m", "final_rules",
                                                       "n_samples")}
            for r in results
        },
    }


def write_regression(out_dir: Path, results: list[dict[str, Any]] | None = None) -> None:
    """Write ``out_dir/regression.json``; run the regression scenarios first if not given."""
    if results is None:
        from cosim.study import RunTask, run_task

        results = [dict(run_task(RunTask(s.name, s)), name=s.name)
                   for s in regression_scenarios()]
    (out_dir / "regression.json").write_text(
        json.dumps(regression_record(results), indent=2, sort_keys=True) + "\n")


RECORD_CHOICES = ("all", "main", "none")


def paper_tasks(out_dir: Path, *, quick: bool = False, main_only: bool = False,
                record: str = "all") -> tuple[list[PaperRun], list[Scenario], list[Scenario],
                                              list[Any]]:
    """Return (table runs, sensitivity scenarios, regression scenarios, run tasks).

    The tasks are :class:`cosim.study.RunTask` named by run, longest first (so the
    workers stay busy); the table runs keep decimated data for the figures.
    """
    from cosim.study import RunTask

    if record not in RECORD_CHOICES:
        raise ValueError(f"record must be one of {', '.join(RECORD_CHOICES)}, got {record!r}")
    runs = paper_runs(quick=quick, main_only=main_only)
    tasks = []
    for r in runs:
        keep = record == "all" or (record == "main" and r.controller in ("pd", "adaptive"))
        tasks.append(RunTask(r.key, r.scenario, str(out_dir / "runs" / f"{r.key}.mcap"),
                             "all" if keep else "none", DECIMATE))
    sens = [] if main_only else sensitivity_scenarios(quick=quick)
    tasks += [RunTask(s.name, s, None, "none") for s in sens]
    reg = regression_scenarios()
    tasks += [RunTask(f"regression_{s.name}", s.replace(name=f"regression_{s.name}"))
              for s in reg]
    tasks.sort(key=lambda t: -(t.scenario.duration or 1e9))
    return runs, sens, reg, tasks


def recorded_samples(tasks: list[Any]) -> int:
    """Return the samples the tasks will record (for the disk-space estimate)."""
    return sum(t.scenario.n_samples for t in tasks if t.out is not None and t.record != "none")


def run_paper(out_dir: Path, *, jobs: int = 1, quick: bool = False, main_only: bool = False,
              record: str = "all", log: Callable[[str], None] = print,
              progress: Callable[[int, int, int], None] | None = None,
              client: Any = None) -> dict[str, dict[str, Any]]:
    """Run the whole experiment and write every result file into ``out_dir``.

    Parameters
    ----------
    out_dir : Path
        Output folder (created); recordings go to ``out_dir/runs``.
    jobs : int
        Worker processes of the Dask LocalCluster (ignored if ``client`` is given).
    quick : bool
        Every run lasts 120 s (a smoke test of the pipeline, not the paper's numbers).
    main_only : bool
        Only the 8 main runs.
    record : str
        Recordings to write: "all", "main" (the main and sharp-corner tables' runs) or
        "none".
    log : callable
        Messages (one line per finished run).
    progress : callable(done, total, failed), optional
        Called after each run.
    client : dask.distributed.Client, optional
        Run on this client instead of a new LocalCluster of ``jobs`` workers.

    Returns
    -------
    dict
        Run name -> result (status, metrics, wall time).
    """
    import contextlib

    from cosim.study import dask_client, run_many

    out_dir.mkdir(parents=True, exist_ok=True)
    runs, sens, reg, tasks = paper_tasks(out_dir, quick=quick, main_only=main_only,
                                         record=record)
    if record != "none":
        (out_dir / "runs").mkdir(exist_ok=True)
    (out_dir / "scenarios").mkdir(exist_ok=True)
    for s in paper_scenarios():
        (out_dir / "scenarios" / f"{s.name}.toml").write_text(scenario_to_toml(s))
    t_start = time.perf_counter()
    results: dict[str, dict[str, Any]] = {}
    with contextlib.ExitStack() as stack:
        if client is None:
            client = stack.enter_context(dask_client(max(1, min(jobs, len(tasks)))))
        if progress is not None:
            progress(0, len(tasks), 0)
        failed = 0
        for row in run_many(tasks, client):
            name = row["run_id"]
            r = results[name] = {"name": name, "status": row["status"],
                                 "message": row["message"], "metrics": row["metrics"],
                                 "wall_s": row["wall_s"], "data": row["data"]}
            failed += r["status"] != "completed"
            m = r["metrics"]
            log(f"{name}: {r['status']} RMS {m['rms_m']:.3f} m max {m['max_m']:.3f} m "
                f"min (t >= {m['min_from_s']:g} s) {m['min_m']:.4f} m rules {m['final_rules']} "
                f"({r['wall_s']:.1f} s wall)")
            if progress is not None:
                progress(len(results), len(tasks), failed)
    log(f"all {len(tasks)} runs in {time.perf_counter() - t_start:.1f} s wall")
    main = {r.key: results[r.key] for r in runs}
    _write_csv(out_dir / "table1.csv", runs, main)
    _write_md(out_dir / "table1.md", runs, main, quick)
    _write_figures(out_dir, runs, main)
    if sens:
        _write_sensitivity(out_dir, main, {s.name: results[s.name] for s in sens}, quick)
    reg_results = [dict(results[f"regression_{s.name}"], name=s.name) for s in reg]
    write_regression(out_dir, reg_results)
    failed_runs = [k for k, v in results.items() if v["status"] != "completed"]
    if failed_runs:
        log(f"runs that did not complete: {', '.join(failed_runs)}")
    return results


def free_bytes(path: Path) -> int:
    """Return the free bytes of the file system holding ``path`` (or its nearest parent)."""
    p = path.resolve()
    while not p.exists():
        p = p.parent
    return shutil.disk_usage(p).free
