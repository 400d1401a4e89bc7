"""The controller and mission FMUs through fmpy: the plant tests' harness (status codes and log
messages kept, C-shaped fmpy calls, every variable type) and a fast path that moves whole
input/output blocks through preallocated ctypes arrays.

``open_model(fmu_dir, version)`` gives a :class:`Model2` (FMI 2.0) or :class:`Model3` (FMI 3.0)
with the same methods, so every test runs on both versions.
"""

from __future__ import annotations

import ctypes
import struct
import subprocess
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from fmi3_harness import Slave3
from fmi_harness import OK, STATUS_NAMES, Slave
from fmpy import read_model_description
from fmpy.fmi2 import fmi2Real, fmi2ValueReference
from fmpy.fmi3 import fmi3Float64, fmi3ValueReference

#: the FMI versions and models of these tests (``cosim.fmu_path(version, model=)``)
VERSIONS = ("2.0", "3.0")
MODELS = ("controller", "mission")

E6 = ("x", "y", "z", "phi", "theta", "psi")
N6 = ("u", "v", "w", "p", "q", "r")
T6 = ("X", "Y", "Z", "K", "M", "N")
#: the controller's inputs in the order of ``step(t, eta, nu, eta_d, eta_d_dot, eta_d_ddot)``
CONTROLLER_INPUTS = ([f"eta.{n}" for n in E6] + [f"nu.{n}" for n in N6]
                     + [f"{p}.{n}" for p in ("eta_d", "eta_d_dot", "eta_d_ddot") for n in E6])
#: its Real outputs, in the order of :func:`python_row`
CONTROLLER_REALS = ([f"{p}.{n}" for p in ("tau", "tau_pd", "f_hat", "alpha") for n in T6]
                    + [f"s.{n}" for n in E6] + ["s_norm", "b_norm"] + [f"w_norm.{n}" for n in T6])
CONTROLLER_INTEGERS = ["n_rules", "rules_added", "projection_active"]
#: the mission's outputs: eta_d, eta_d_dot, eta_d_ddot, current speed and direction
MISSION_OUTPUTS = ([f"{p}.{n}" for p in ("eta_d", "eta_d_dot", "eta_d_ddot") for n in E6]
                   + ["current.speed", "current.direction"])


def model_fmu(model: str, version: str) -> Path:
    """The installed archive of a model and FMI version."""
    from cosim import fmu_path

    return fmu_path(version, model=model)


def python_row(diag: Mapping[str, Any]) -> tuple[np.ndarray, list[int]]:
    """The Python controller's diagnostics() as (CONTROLLER_REALS, CONTROLLER_INTEGERS) values."""
    s = np.asarray(diag["s"])
    reals = np.concatenate([diag["tau"], diag["tau_pd"], diag["f_hat"], diag["alpha"], s,
                            [np.sqrt(np.sum(s * s)), diag["b_norm"]], diag["w_norms"]])
    return reals, [int(diag["n_rules"]), int(diag["rules_added"]), int(diag["projection_active"])]


class Model2(Slave):
    """One FMI 2.0 instance of a model FMU."""

    def block(self, inputs: Sequence[str], outputs: Sequence[str]) -> Block:
        return Block(self, inputs, outputs, fmi2ValueReference, fmi2Real,
                     lambda vr, n, v: self.fmu.fmi2SetReal(self.c, vr, n, v),
                     lambda vr, n, v: self.fmu.fmi2GetReal(self.c, vr, n, v))


class Model3(Slave3):
    """One FMI 3.0 instance of a model FMU."""

    def block(self, inputs: Sequence[str], outputs: Sequence[str]) -> Block:
        return Block(self, inputs, outputs, fmi3ValueReference, fmi3Float64,
                     lambda vr, n, v: self.fmu.fmi3SetFloat64(self.c, vr, n, v, n),
                     lambda vr, n, v: self.fmu.fmi3GetFloat64(self.c, vr, n, v, n))


Model = Model2 | Model3


class Block:
    """Fixed Real inputs and outputs moved through preallocated ctypes arrays (the fast path)."""

    def __init__(self, model: Any, inputs: Sequence[str], outputs: Sequence[str], vr_type: Any,
                 real_type: Any, set_fn: Any, get_fn: Any) -> None:
        self.model = model
        self.n_in, self.n_out = len(inputs), len(outputs)
        self._vr_in = (vr_type * self.n_in)(*model.refs(inputs))
        self._vr_out = (vr_type * self.n_out)(*model.refs(outputs))
        self._in = np.zeros(self.n_in)
        self._out = np.zeros(self.n_out)
        self._in_c = self._in.ctypes.data_as(ctypes.POINTER(real_type))
        self._out_c = self._out.ctypes.data_as(ctypes.POINTER(real_type))
        self._set, self._get = set_fn, get_fn

    def set(self, values: np.ndarray) -> None:
        self._in[:] = values
        self._set(self._vr_in, self.n_in, self._in_c)

    def get(self) -> np.ndarray:
        self._get(self._vr_out, self.n_out, self._out_c)
        return self._out.copy()


def open_model(fmu_dir: Path | str, version: str, name: str = "m") -> Model:
    """An instance of the extracted FMU of that FMI version ("2.0" or "3.0"), instantiated."""
    model: Model = Model2(fmu_dir, instance_name=name) if version == "2.0" else \
        Model3(fmu_dir, instance_name=name)
    if not model.instantiate():
        raise RuntimeError(f"instantiation failed: {model.messages_since(0)}")
    return model


def start(model: Model, values: Mapping[str, Any] | None = None, t0: float = 0.0) -> int:
    """Set up (start time t0), enter Initialization Mode, set ``values``, exit; the exit status."""
    for what, status in (("setup", model.setup(t0)), ("enter", model.enter_init()),
                         ("set", model.set(values or {}))):
        if status != OK:
            raise RuntimeError(f"{what}: {STATUS_NAMES[status]} {model.messages_since(0)}")
    return model.exit_init()


def controller_parameters(kind: str = "adaptive", **options: Any) -> dict[str, Any]:
    """The controller FMU's parameters for a scenario's ``kind`` and ``[controller.options]``.

    Vector options become their 1-based entries (``lam[1]`` ...), ``K_d`` the full matrix
    ``K_d[i,j]`` (a number or 6 numbers on the diagonal), ``M = None`` and ``input_scale = None``
    the FMU's 0 (the default).
    """
    values: dict[str, Any] = {"kind": kind}
    for name, value in options.items():
        if name in ("lam", "F_max", "M"):
            if value is None:
                continue
            vec = np.broadcast_to(np.asarray(value, dtype=float), (6,))
            values.update({f"{name}[{i + 1}]": float(vec[i]) for i in range(6)})
        elif name == "K_d":
            arr = np.asarray(value, dtype=float)
            mat = np.diag(np.broadcast_to(arr, (6,))) if arr.ndim <= 1 else arr
            values.update({f"K_d[{i + 1},{j + 1}]": float(mat[i, j])
                           for i in range(6) for j in range(6)})
        elif name == "input_scale":
            if value is not None:
                values.update({f"input_scale[{i + 1}]": float(v) for i, v in enumerate(value)})
        elif name == "backend":
            continue  # the FMU has one implementation
        else:
            values[name] = value
    return values


# ---- a fixed schedule per model, for binaries run outside Python (model_runner.cpp) -----------

#: fmu_src/tests/model_runner.cpp: runs an FMI 2.0 model library on a schedule, writes its outputs
RUNNER_SOURCE = Path(__file__).resolve().parents[2] / "fmu_src" / "tests" / "model_runner.cpp"


@dataclass(frozen=True)
class Schedule:
    """Integer parameters, then per step: set the Real inputs, doStep(t, h), read the outputs."""

    integers: dict[str, int]
    inputs: list[str]
    outputs: list[str]
    steps: list[tuple[float, float, np.ndarray]]


def schedule_of(model: str) -> Schedule:
    """The controller: 1500 steps of random inputs, 300 rules at most (the rule base grows); the
    mission: 3200 steps of 0.5 s with no inputs (its whole triangle and past it)."""
    if model == "controller":
        rng = np.random.default_rng(4)
        scale = np.tile([2.0, 2.0, 2.0, 0.3, 0.3, 0.3], 5)
        return Schedule({"max_rules": 300}, CONTROLLER_INPUTS, CONTROLLER_REALS,
                        [(k * 0.01, 0.01, rng.uniform(-1.0, 1.0, 30) * scale) for k in range(1500)])
    return Schedule({}, [], MISSION_OUTPUTS, [(k * 0.5, 0.5, np.zeros(0)) for k in range(3200)])


def run_schedule(folder: Path, version: str, schedule: Schedule) -> np.ndarray:
    """The schedule through fmpy on the extracted FMU's binary for this machine.

    Returns (steps, outputs)."""
    model = open_model(folder, version)
    try:
        assert start(model, schedule.integers) == OK
        block = model.block(schedule.inputs, schedule.outputs)
        rows = []
        for t, h, x in schedule.steps:
            if schedule.inputs:
                block.set(x)
            assert model.do_step(t, h) == OK, model.messages_since(0)[-1:]
            rows.append(block.get())
    finally:
        model.free()
    return np.array(rows)


def _hexbits(x: float) -> str:
    return struct.pack(">d", x).hex()


def run_runner(command: Sequence[str], library: Path, folder: Path, schedule: Schedule,
               work: Path, env: Mapping[str, str] | None = None) -> np.ndarray:
    """The schedule through ``command`` (model_runner, e.g. under wine) on ``library``."""
    md = read_model_description(str(folder))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    lines = [f"integers {len(schedule.integers)} "
             + " ".join(f"{vr[k]} {v}" for k, v in schedule.integers.items()),
             f"inputs {len(schedule.inputs)} " + " ".join(str(vr[n]) for n in schedule.inputs),
             f"outputs {len(schedule.outputs)} " + " ".join(str(vr[n]) for n in schedule.outputs),
             f"steps {len(schedule.steps)}"]
    lines += [" ".join([_hexbits(t), _hexbits(h), *map(_hexbits, x)])
              for t, h, x in schedule.steps]
    given, result = work / "in.txt", work / "out.txt"
    given.write_text("\n".join(lines) + "\n")
    proc = subprocess.run([*command, str(library), md.guid, str(given), str(result)],
                          capture_output=True, text=True, env=None if env is None else dict(env),
                          timeout=900)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    return np.array([[struct.unpack(">d", bytes.fromhex(w))[0] for w in line.split()]
                     for line in result.read_text().splitlines()])


def assert_agree(other: np.ndarray, linux: np.ndarray, names: Sequence[str], what: str) -> None:
    """Within 1e-12 of each output's range of the Linux binary's run (another libm: exp, sin, cos,
    atan2 may differ in the last bit; a code-generation or ABI difference is 1e-8 or worse)."""
    assert other.shape == linux.shape and np.isfinite(other).all()
    scale = np.maximum(np.abs(linux).max(axis=0), 1e-300)
    rel = np.abs(other - linux).max(axis=0) / scale
    same = int(np.all(other == linux, axis=1).sum())
    print(f"{what} vs fmpy/linux over {len(linux)} steps: {same} rows bit-identical, "
          f"max relative difference {rel.max():.3g} ({names[int(rel.argmax())]})")
    assert rel.max() <= 1e-12, dict(zip(names, rel, strict=True))
