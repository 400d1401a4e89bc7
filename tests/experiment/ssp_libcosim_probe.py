"""Run an SSP package with OSP libcosim (libcosimpy) to its stop time and print one JSON line.

Usage: ``python ssp_libcosim_probe.py PACKAGE.ssp STEP_NS N_STEPS`` (``STEP_NS`` 0: no step
size passed, libcosim takes the package's ``osp:FixedStepAlgorithm`` annotation). Prints the
plant's eta and the controller's tau after every step, the controller's final rule count, the
execution's time and the wall time of loading and of stepping. libcosim crashes on some load
errors, so the tests run this in a subprocess.
"""

from __future__ import annotations

import json
import sys
import time

from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
from libcosimpy.CosimObserver import CosimObserver

ETA = [f"eta.{n}" for n in ("x", "y", "z", "phi", "theta", "psi")]
TAU = [f"tau.{n}" for n in ("X", "Y", "Z", "K", "M", "N")]


def main() -> None:
    path, step_ns, n_steps = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
    log_output_level(CosimLogLevel.WARNING)
    t = time.perf_counter()
    execution = (CosimExecution.from_ssp_file(ssp_path=path) if step_ns == 0
                 else CosimExecution.from_ssp_file(ssp_path=path, step_size=step_ns))
    load_s = time.perf_counter() - t
    index = {info.name.decode(): info.index for info in execution.slave_infos()}
    refs = {name: {v.name.decode(): v.reference for v in execution.slave_variables(i)}
            for name, i in index.items()}
    observer = CosimObserver.create_last_value()
    assert execution.add_observer(observer=observer)
    eta_refs = [refs["plant"][n] for n in ETA]
    tau_refs = [refs["controller"][n] for n in TAU]
    plant, controller = index["plant"], index["controller"]
    rows, taus = [], []
    t = time.perf_counter()
    for _ in range(n_steps):
        assert execution.step(), "libcosim step failed"
        rows.append(observer.last_real_values(plant, eta_refs))
        taus.append(observer.last_real_values(controller, tau_refs))
    step_s = time.perf_counter() - t
    rules = observer.last_integer_values(controller, [refs["controller"]["n_rules"]])[0]
    status = execution.status()
    print(json.dumps({"eta": rows, "tau": taus, "n_rules": rules, "time_ns": status.current_time,
                      "error_code": status.error_code, "load_s": load_s, "step_s": step_s,
                      "components": sorted(index)}))


if __name__ == "__main__":
    main()
