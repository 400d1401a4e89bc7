"""Closed loop without the FMU: the test plant of controllers_plant.py on a path with a turn and
the paper's current (0.5 + 0.1 sin(0.01 t) kn towards 50 + 10 sin(0.01 t) deg), h = 0.01 s.

400 s of simulated time: north leg (146 s), a 90 deg turn of radius 50 m (38 s), east leg; the
error is judged over the last 100 s. With the paper's gamma_w = 1000 a leg is learned with a
time constant of about (K_d + rho/delta)/gamma_w = 50 s, so the test also runs a larger
gamma_w = 1e4 (stated here, as the brief allows) to show the converged behaviour in short
wall time; the paper's gain is checked too, with a margin that fits its slower learning.
"""

import numpy as np
import pytest
from controllers_plant import run_closed_loop

from controllers import AdaptiveFNNController, PDController

DURATION = 400.0
TEST_GAMMA_W = 1e4


@pytest.fixture(scope="module")
def runs():
    ctrls = {
        "pd": PDController(),
        "off": AdaptiveFNNController(gamma_w=0.0),
        "paper": AdaptiveFNNController(),
        "fast": AdaptiveFNNController(gamma_w=TEST_GAMMA_W),
    }
    out = {}
    for name, ctrl in ctrls.items():
        t, err, diags = run_closed_loop(ctrl, DURATION)
        late = t >= DURATION - 100.0
        out[name] = {
            "t": t,
            "err": err,
            "diags": diags,
            "rms_late": float(np.sqrt(np.mean(err[late] ** 2))),
            "max_late": float(err[late].max()),
        }
    print({k: (round(v["rms_late"], 4), round(v["max_late"], 4)) for k, v in out.items()})
    return out


def test_learning_off_already_beats_pd(runs):
    # PD + the boundary-layer robust term (extra gain rho/delta = 3e4 on b)
    assert runs["off"]["rms_late"] < 0.6 * runs["pd"]["rms_late"]


def test_adaptive_well_below_pd_and_below_learning_off(runs):
    pd, off, fast = runs["pd"]["rms_late"], runs["off"]["rms_late"], runs["fast"]["rms_late"]
    assert fast < 0.1 * pd
    assert fast < 0.2 * off
    assert runs["fast"]["max_late"] < 0.2 * runs["off"]["max_late"]


def test_paper_gain_learns_too(runs):
    paper, off = runs["paper"]["rms_late"], runs["off"]["rms_late"]
    assert paper < 0.85 * off
    assert paper < 0.4 * runs["pd"]["rms_late"]


@pytest.mark.parametrize("name", ["paper", "fast"])
def test_fnn_share_of_tau_grows(runs, name):
    """'After learning, the output of the adaptive controller and of the FNN are very close'."""
    diags = [d for d in runs[name]["diags"] if np.linalg.norm(d["tau"]) > 0.0]
    t = np.array([d["t"] for d in diags])
    gap = np.array(
        [np.linalg.norm(d["tau"] - d["f_hat"]) / np.linalg.norm(d["tau"]) for d in diags]
    )
    early = gap[t <= (3.0 if name == "fast" else 20.0)].mean()
    late = gap[t >= DURATION - 50.0].mean()
    print(f"{name}: ||tau - f_hat|| / ||tau|| early {early:.3f}, last 50 s {late:.3f}")
    assert early > 0.5  # at first tau is PD + robust term
    # fast: f_hat ~ tau; paper gain: most of tau comes from the FNN after ~400 s
    assert late < (0.05 if name == "fast" else 0.6)
    assert late < 0.7 * early


def test_rule_count_and_weights_stay_bounded(runs):
    for name in ("paper", "fast"):
        last = runs[name]["diags"][-1]
        assert 1 <= last["n_rules"] < 100
        assert np.all(np.isfinite(last["w_norms"]))
    assert runs["off"]["diags"][-1]["n_rules"] == 0


@pytest.mark.parametrize("name", ["paper", "fast"])
def test_growth_stops_on_a_revisited_region(runs, name):
    """On the east leg the inputs stay in a covered region: no rule is added after settling."""
    diags = runs[name]["diags"]
    n_at = {round(d["t"]): d["n_rules"] for d in diags}
    assert n_at[250] == n_at[399]
