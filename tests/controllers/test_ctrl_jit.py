"""When the kernels are compiled (controllers.jit) and that it changes no result, bit for bit.

Whether the kernels are compiled is a property of the process, so every test that depends on
it runs tests/controllers/jit_probe.py in a fresh process with its own ``AUV_COSIM_JIT``.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from controllers import AdaptiveFNNController, ConfigError, PDController, jit
from controllers import _kernels as K

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
PROBE = HERE / "jit_probe.py"


def probe(tmp_path: Path, case: str, mode: str | None, *options: str) -> tuple[dict, dict]:
    """Run the probe in a fresh process; return its JSON report and its saved arrays."""
    env = dict(os.environ)
    env.pop(jit.ENV_VAR, None)
    if mode is not None:
        env[jit.ENV_VAR] = mode
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), str(HERE), env.get("PYTHONPATH", "")])
    out = tmp_path / f"{case}-{mode}-{'-'.join(options)}.npz"
    proc = subprocess.run(
        [sys.executable, str(PROBE), case, str(out), *options],
        env=env, capture_output=True, text=True, timeout=600,
    )
    assert proc.returncode == 0, proc.stderr
    with np.load(out) as z:
        arrays = {k: z[k] for k in z.files}
    return json.loads(proc.stdout.strip().splitlines()[-1]), arrays


def same_bits(a: dict, b: dict) -> None:
    for key in a:
        assert a[key].shape == b[key].shape, key
        assert a[key].tobytes() == b[key].tobytes(), key  # bit for bit, -0.0 and NaN included


@pytest.fixture(scope="module")
def interpreted(tmp_path_factory):
    """Reports and arrays of each probe case under AUV_COSIM_JIT=never (computed once)."""
    tmp = tmp_path_factory.mktemp("never")
    cache: dict[str, tuple[dict, dict]] = {}

    def get(case: str) -> tuple[dict, dict]:
        if case not in cache:
            cache[case] = probe(tmp, case, "never")
        return cache[case]

    return get


@pytest.mark.parametrize("case", ["growth", "tanh_eta", "pd", "closed_loop"])
def test_interpreted_and_compiled_kernels_are_bit_identical(case, interpreted, tmp_path):
    """Every step's tau and diagnostics, the final weights and centres: the same bits."""
    rep_i, arr_i = interpreted(case)
    rep_c, arr_c = probe(tmp_path, case, "always")
    assert not rep_i["compiled"] and rep_c["compiled"] and rep_c["switch_step"] == 0
    if case != "closed_loop":  # the test plant itself is compiled with numba
        assert not rep_i["numba_imported"]
    same_bits(arr_i, arr_c)
    if case == "growth":  # the options do what they are there for
        assert rep_i["n_rules"] >= 150 and rep_i["projections"] > 100
    if case == "tanh_eta":
        assert rep_i["n_rules"] >= 100
    if case == "closed_loop":
        assert rep_i["n_rules"] >= 40
    assert np.all(np.isfinite(arr_i["rows"]))


def test_switching_in_the_middle_of_a_run_changes_nothing(interpreted, tmp_path):
    """With a small budget the automatic switch happens while the rules grow; same bits."""
    _, arr_i = interpreted("growth")
    rep, arr = probe(tmp_path, "growth", None, "--budget", "0.02")
    assert rep["compiled"] and 0 < rep["switch_step"] < 499
    assert rep["interpreted_s"] >= 0.02
    same_bits(arr_i, arr)


def test_a_short_loop_stays_interpreted_and_never_imports_numba(tmp_path):
    rep, _ = probe(tmp_path, "pd", None, "--steps", "100")
    assert not rep["compiled"] and not rep["numba_imported"]
    assert 0 < rep["interpreted_s"] < jit.AUTO_BUDGET_S


def test_a_user_loop_is_compiled_after_the_budget(tmp_path):
    """No announcement: the interpreted time reaches AUTO_BUDGET_S, then the kernels compile
    (a 500-step loop growing 150+ rules spends more than 0.4 s interpreted)."""
    rep, _ = probe(tmp_path, "growth", None)
    assert rep["compiled"] and rep["switch_step"] is not None
    assert rep["interpreted_s"] >= jit.AUTO_BUDGET_S


def test_an_announced_long_run_compiles_at_its_first_steps(tmp_path):
    rep, _ = probe(tmp_path, "pd", None, "--prepare", "100000", "--steps", "50")
    assert rep["compiled"] and rep["switch_step"] <= 2
    assert rep["interpreted_s"] < 0.05


def test_an_announced_short_run_stays_interpreted(tmp_path):
    rep, _ = probe(tmp_path, "pd", None, "--prepare", "100", "--steps", "100")
    assert not rep["compiled"] and not rep["numba_imported"]


def test_never_forbids_compiling_even_on_request(tmp_path):
    rep, _ = probe(tmp_path, "pd", "never", "--prepare", "10000000", "--compile", "--steps", "300")
    assert rep["compile_kernels"] is False
    assert not rep["compiled"] and not rep["numba_imported"]


def test_always_compiles_on_request_before_any_step(tmp_path):
    rep, _ = probe(tmp_path, "pd", "always", "--prepare", "1", "--steps", "1")
    assert rep["compiled"] and rep["switch_step"] == 0 and rep["interpreted_s"] == 0.0
    rep, _ = probe(tmp_path, "pd", "ALWAYS ", "--compile", "--steps", "1")
    assert rep["compile_kernels"] is True and rep["interpreted_s"] == 0.0


def test_a_bad_mode_fails_the_first_step_naming_the_variable(tmp_path):
    env = dict(os.environ, AUV_COSIM_JIT="fast")
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")])
    code = (
        "import numpy as np\n"
        "from controllers import PDController, ConfigError\n"
        "z = np.zeros(6)\n"
        "try:\n"
        "    PDController().step(0.0, z, z, z, z, z)\n"
        "except ConfigError as exc:\n"
        "    print(exc)\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "AUV_COSIM_JIT='fast' is not a JIT mode" in proc.stdout


@pytest.mark.parametrize(
    ("raw", "want"),
    [(None, "auto"), ("", "auto"), ("auto", "auto"), ("always", "always"),
     (" Never ", "never"), ("ALWAYS", "always")],
)
def test_mode_reads_the_environment(monkeypatch, raw, want):
    if raw is None:
        monkeypatch.delenv(jit.ENV_VAR, raising=False)
    else:
        monkeypatch.setenv(jit.ENV_VAR, raw)
    assert jit.mode() == want


@pytest.mark.parametrize("raw", ["fast", "1", "yes", "on", "always,never"])
def test_a_bad_mode_is_a_config_error_naming_the_variable(monkeypatch, raw):
    monkeypatch.setenv(jit.ENV_VAR, raw)
    with pytest.raises(ConfigError, match=r"AUV_COSIM_JIT=.* is not a JIT mode: use always, "
                                          r"never or auto") as info:
        jit.mode()
    assert repr(raw) in str(info.value)
    assert isinstance(info.value, ValueError)
    with pytest.raises(ConfigError, match="AUV_COSIM_JIT"):
        jit.prepare(10)
    with pytest.raises(ConfigError, match="AUV_COSIM_JIT"):
        jit.compile_kernels()


@pytest.mark.parametrize("n", [-1, 1.5, True, "100", None])
def test_prepare_refuses_a_bad_step_count(n, monkeypatch):
    monkeypatch.delenv(jit.ENV_VAR, raising=False)
    with pytest.raises(ConfigError, match="n_steps must be an integer >= 0"):
        jit.prepare(n)


def test_prepare_takes_numpy_integers(monkeypatch):
    monkeypatch.delenv(jit.ENV_VAR, raising=False)
    jit.prepare(np.int64(0))


def test_the_cli_refuses_a_bad_mode_as_bad_input(monkeypatch, capsys):
    from cosim.cli import main

    monkeypatch.setenv(jit.ENV_VAR, "fast")
    scenario = ROOT / "results" / "scenarios" / "triangle_adaptive.toml"
    assert main(["run", str(scenario), "--duration", "1"]) == 2
    err = capsys.readouterr().err
    assert "error: AUV_COSIM_JIT='fast' is not a JIT mode" in err


def test_compile_kernels_puts_cached_strict_dispatchers_in_place(monkeypatch):
    """After compile_kernels() every kernel is a numba dispatcher with the on-disk cache on
    (the JIT cost is paid once per installation) and fastmath off (the floats stay those of
    the interpreted kernels and of the numpy reference)."""
    from numba.core.registry import CPUDispatcher

    monkeypatch.delenv(jit.ENV_VAR, raising=False)
    assert jit.compile_kernels() is True and jit.is_compiled()
    names = [name for namespace, name, _ in jit._KERNELS if namespace is vars(K)]
    assert {"tracking_front", "fnn_forward", "weight_update", "adaptive_step", "adaptive_finish",
            "pd_step", "robust_term", "scale_clip", "_all_finite"} <= set(names)
    for name in names:
        f = getattr(K, name)
        assert isinstance(f, CPUDispatcher), name
        assert not f.targetoptions.get("fastmath", False), name
        assert type(f._cache).__name__ == "FunctionCache", name  # cache=True
    # the controllers run the compiled kernels (and the same floats as the reference path)
    z = np.zeros(6)
    eta_d = np.array([1.0, 0, 0, 0, 0, 0])
    for make in (PDController, AdaptiveFNNController):
        tau = make().step(0.0, z, z, eta_d, z, z)
        ref = make(backend="numpy").step(0.0, z, z, eta_d, z, z)
        np.testing.assert_allclose(tau, ref, rtol=1e-12)
    assert jit.compile_kernels() is True  # once only


def test_a_kernel_held_before_compiling_runs_compiled_after(tmp_path):
    """A caller that bound an entry kernel before the switch gets the compiled one too."""
    env = dict(os.environ)
    env.pop(jit.ENV_VAR, None)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")])
    code = (
        "import numpy as np\n"
        "from controllers import _kernels as K, jit\n"
        "held = K.pd_step\n"
        "z = np.zeros(6); out = np.zeros(K.OUT_LEN); lam = np.full(6, 0.1)\n"
        "Kd = np.eye(6).ravel()\n"
        "held(z, z, z, z, z, lam, Kd, out)\n"
        "before = jit.interpreted_seconds()\n"
        "assert jit.compile_kernels() and held is not K.pd_step\n"
        "held(z, z, z, z, z, lam, Kd, out)\n"
        "print(before > 0, jit.interpreted_seconds() == before)\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["True", "True"]
