"""Seeded FMU fuzzer: random FMI call sequences with random and hostile arguments.

Usage: ``python fuzz_probe.py FMU_DIR FMI_VERSION SEED N_CASES N_CALLS [LIBRARY DRIVER...]``
(an extracted FMU of the project: the plant, the controller or the mission; the names come from
its XML). With LIBRARY and a DRIVER command the calls go to that library through the ``fmi_wire``
driver (``fmi_wire.py``), e.g. ``qemu-aarch64 -L /usr/aarch64-linux-gnu fmi_wire`` for the
aarch64-linux binary; without them through fmpy to the FMU's binary of this machine.
Runs in its own process (the test gives it a timeout, so a crash or a hang fails the test without
taking pytest down). Every case makes a fresh instance and a shadow instance and then makes
N_CALLS random calls: set/get of random (also unknown) value references with hostile values,
enter/exit initialization, doStep with hostile t and h, terminate, reset, get/set/serialize of
FMU states and corrupted blobs, freeing the instance (sometimes twice) and going on with a new one,
and calls through the freed handles. After every call it checks:

- the status is OK or Error (never Warning, Discard, Fatal);
- a refused call (Error) left the instance unchanged: its serialized state is the same bytes;
- a doStep that returned OK advanced consistently: the shadow, restored to the state before the
  step and stepped alike, returns OK and the same serialized state, and every output is finite;
- a set that returned OK stored the values (read back equal);
- a call through a freed handle returns Error, logs nothing and leaves the live instance as it was;
  a new instance never gets a freed handle back.

Prints one JSON line: cases, calls, per-function outcome counts and the failures (empty = pass).
"""

from __future__ import annotations

import json
import math
import sys
from collections import Counter
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from fmi3_harness import Slave3  # noqa: E402
from fmi_harness import ERROR, OK, STATUS_NAMES, Roles, Slave  # noqa: E402

HOSTILE = [0.0, -0.0, 1.0, -1.0, 5e-324, 1e-300, 1e-7, 1e-6, 0.01, 0.1, 0.37, 3600.0, 3600.0001,
           1e9, 1e308, -1e308, math.inf, -math.inf, math.nan]

KINDS = ["set", "get", "setup", "enter", "exit", "step", "terminate", "reset", "state", "blob",
         "free", "stale"]
STALE_OPS = ["set", "get", "step", "enter_init", "exit_init", "terminate", "reset", "restore"]
WEIGHTS = [0.18, 0.08, 0.05, 0.04, 0.04, 0.31, 0.03, 0.03, 0.09, 0.09, 0.02, 0.04]
# a model with Integer or String variables (the controller, the mission) also gets "typed" calls:
# sets of them with hostile values, taken from the steps' share
TYPED_KINDS = [*KINDS, "typed"]
TYPED_WEIGHTS = [*WEIGHTS[:5], 0.25, *WEIGHTS[6:], 0.06]
HOSTILE_INT = [-2**31, 2**31 - 1, -1, 0, 1, 2, 7, 64, 500, 10**6, 10**8]
HOSTILE_TEXT: list[str | bytes | None] = [
    None, "", "adaptive", "pd", "tanh", "boundary", "eta", "body", "sharp", "rounded", "comb",
    "3d", "constant", "none", "paper", "PD", " adaptive", "adaptive\n", "x" * 100_000,
    b"\xff\xfe\x00", "%s%n%s%d"]


def run_case(make, rng: np.random.Generator, n_calls: int, outcomes: Counter,
             failures: list) -> int:
    main, shadow = make("fuzz"), make("shadow")
    if not (main.instantiate(logging_on=False) and shadow.instantiate(logging_on=False)):
        failures.append("instantiate failed")
        return 0
    names = list(main.vr)
    roles = Roles.of(main.md)
    reals = [n for n in names if main.kind[n] in ("Real", "Float64")]
    inputs = roles.real_inputs or reals  # the mission has no inputs: its parameters, then
    outputs = roles.real_outputs
    integers = [n for n in names if main.kind[n] in ("Integer", "Int32")]
    strings = [n for n in names if main.kind[n] == "String"]
    kinds, weights = (TYPED_KINDS, TYPED_WEIGHTS) if integers or strings else (KINDS, WEIGHTS)

    def initial() -> dict[str, float]:  # a value for the first input (none for the mission)
        return {inputs[0]: float(rng.uniform(-2000, 2000))} if roles.real_inputs else {}

    if rng.random() < 0.7:  # most cases start from Step Mode, so that steps get exercised
        main.initialize(initial(), start=float(rng.uniform(0, 100)))
    blobs: list[bytes] = []
    freed: list = []  # handles of instances this case freed (stale from then on)
    calls = 0

    def value() -> float:
        if rng.random() < 0.5:
            return float(rng.choice(HOSTILE))
        return float(rng.normal(0.0, 10.0 ** rng.integers(-3, 6)))

    for _ in range(n_calls):
        kind = str(rng.choice(kinds, p=weights))
        before = main.snapshot()
        status = None
        if kind == "set":
            k = int(rng.integers(1, 4))
            pool = inputs if rng.random() < 0.6 else reals
            refs: list[str | int] = [str(rng.choice(pool)) if rng.random() < 0.9
                                     else int(rng.integers(0, 300)) for _ in range(k)]
            vals = [value() if rng.random() < 0.5 else float(rng.uniform(-500, 500)) for _ in refs]
            status = main.set_real(refs, vals)
            if status == OK:
                got = main.get_real_status(refs)
                if got[0] == OK:
                    vrs = main.refs(refs)  # a name and its number are the same variable
                    last = dict(zip(vrs, vals, strict=True))
                    ok = all(g == last[r] for g, r in zip(got[1], vrs, strict=True))
                    if not ok:
                        failures.append(f"set {refs}={vals} read back {list(got[1])}")
        elif kind == "typed":
            if strings and (not integers or rng.random() < 0.5):
                name = str(rng.choice(strings))
                text = HOSTILE_TEXT[int(rng.integers(0, len(HOSTILE_TEXT)))]
                status = main.set_string([name], [text])
                if status == OK and isinstance(text, str) and _read(main.get_string, name) \
                        not in (None, [text]):
                    failures.append(f"set {name}={text[:20]!r} read back otherwise")
            else:
                name = str(rng.choice(integers))
                number = HOSTILE_INT[int(rng.integers(0, len(HOSTILE_INT)))]
                status = main.set_integer([name], [number])
                if status == OK and _read(main.get_integer, name) not in (None, [number]):
                    failures.append(f"set {name}={number} read back otherwise")
        elif kind == "get":
            refs = [str(rng.choice(names)) if rng.random() < 0.9 else int(rng.integers(0, 300))]
            if main.kind.get(str(refs[0]), "Real") != "Boolean":
                status = main.get_real_status(refs)[0]
        elif kind == "setup":
            status = main.setup(value(), None if rng.random() < 0.5 else value())
            # FMI 3.0 takes the experiment at enter_init
            if getattr(main, "fmi_version", "2.0") == "3.0":
                continue
        elif kind == "enter":
            if getattr(main, "fmi_version", "2.0") == "3.0" and rng.random() < 0.5:
                main.setup(value(), None)
            status = main.enter_init()
        elif kind == "exit":
            status = main.exit_init()
        elif kind == "step":
            h = value() if rng.random() < 0.4 else float(rng.uniform(1e-4, 0.5))
            tc = _time_of(before) if rng.random() < 0.85 else value()
            status = main.do_step(tc, h)
            if status == OK:
                if shadow.restore(before) != OK or shadow.do_step(tc, h) != OK:
                    failures.append(f"shadow refused the step ({tc}, {h}) the FMU accepted")
                elif shadow.snapshot() != main.snapshot():
                    failures.append(f"step ({tc}, {h}) is not reproducible")
                elif not np.all(np.isfinite(main.get_real(outputs))):
                    failures.append(f"step ({tc}, {h}) gave non-finite outputs")
        elif kind == "terminate":
            status = main.terminate()
        elif kind == "reset":
            status = main.reset()
        elif kind == "state":
            blobs.append(before)
            status = main.restore(blobs[int(rng.integers(0, len(blobs)))])
        elif kind == "blob":
            blob = bytearray(blobs[-1] if blobs else before)
            for _ in range(int(rng.integers(1, 4))):
                blob[int(rng.integers(0, len(blob)))] ^= int(rng.integers(1, 256))
            if rng.random() < 0.2:
                blob = blob[: int(rng.integers(0, len(blob)))]
            status = main.restore(bytes(blob))
        elif kind == "free":  # free, maybe free again, and go on with a new instance
            n = len(main.log)
            freed.append(main.free_instance())
            if rng.random() < 0.5:
                main.c = freed[-1]
                main.free_instance()
            if not main.instantiate(logging_on=False):
                failures.append("instantiate after a free failed")
                break
            if main.c in freed:
                failures.append("a freed handle was handed out again")
            if len(main.log) != n:
                failures.append(f"logging around a free: {main.messages_since(n)}")
            if rng.random() < 0.7:
                main.initialize(initial())
            status = OK
        elif kind == "stale":  # through a freed handle: refused, silent, the live one untouched
            if not freed:
                continue
            live, main.c = main.c, freed[int(rng.integers(0, len(freed)))]
            n = len(main.log)
            op = str(rng.choice(STALE_OPS))
            if op == "set":
                status = main.set_real([roles.some_real()], [value()])
            elif op == "get":
                status = main.get_real_status([outputs[0]])[0]
            elif op == "step":
                status = main.do_step(_time_of(before), 0.01)
            elif op == "restore":
                status = main.restore(before)
            else:
                status = getattr(main, op)()
            if rng.random() < 0.3:
                main.free_instance()  # freeing it once more
            main.c = live
            if status != ERROR:
                failures.append(f"{op} through a freed handle returned {STATUS_NAMES[status]}")
            if len(main.log) != n:
                failures.append(f"{op} through a freed handle logged {main.messages_since(n)}")
        if status is None:
            continue
        calls += 1
        outcomes[f"{kind}:{STATUS_NAMES[status]}"] += 1
        if status not in (OK, ERROR):
            failures.append(f"{kind} returned {STATUS_NAMES[status]}: "
                            f"{main.messages_since(0)[-1:]}")
        if status == ERROR and main.snapshot() != before:
            failures.append(f"refused {kind} changed the instance: {main.messages_since(0)[-1:]}")
    main.free()
    shadow.free()
    return calls


def _read(get, name: str) -> list | None:
    """get([name]), or None where the state allows no get (Instantiated)."""
    try:
        return get([name])
    except RuntimeError:
        return None


def _time_of(blob: bytes) -> float:
    """The FMU's time in a serialized state: the fifth field of the generic part that follows
    the 80-byte header (fmu_src/fmicore/instance.cpp, GenericState)."""
    return float(np.frombuffer(blob[80 + 24: 80 + 32], dtype=np.float64)[0])


def main() -> None:
    fmu_dir, version, seed, n_cases, n_calls = sys.argv[1], sys.argv[2], *map(int, sys.argv[3:6])
    cls = Slave if version == "2.0" else Slave3
    made: list = []
    session = None
    if len(sys.argv) > 7:  # LIBRARY DRIVER...: through the wire driver
        from fmi_wire import WireSession, WireSlave

        session = WireSession(sys.argv[7:], version, sys.argv[6])

    def make(name: str):
        s = (cls(fmu_dir, instance_name=name) if session is None
             else WireSlave(session, fmu_dir, name))
        made.append(s)
        return s

    rng = np.random.default_rng(seed)
    outcomes: Counter = Counter()
    failures: list[str] = []
    calls = 0
    for _ in range(n_cases):
        calls += run_case(make, rng, n_calls, outcomes, failures)
    if session is not None and session.close() != 0:
        failures.append("the fmi_wire driver exited with an error")
    print(json.dumps({"version": version, "seed": seed, "cases": n_cases, "calls": calls,
                      "outcomes": dict(sorted(outcomes.items())), "failures": failures[:20],
                      "n_failures": len(failures)}))


if __name__ == "__main__":
    main()
