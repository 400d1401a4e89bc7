"""``auv-cosim export-ssp``: a scenario's whole closed loop as an SSP 1.0 package.

The package (a zip, ``.ssp``) holds ``SystemStructure.ssd`` and the three FMUs under
``resources/``: the plant (``AUV6DOF.fmu``, or the scenario's ``[plant] fmu``), the controller
(``AUVController.fmu``) and the mission (``AUVMission.fmu``), of one FMI version (``--fmi``,
default 2.0, the version OSP libcosim imports). The SSD names them ``plant``, ``controller``
and ``mission`` and connects them by name:

- ``plant`` ``eta.*``, ``nu.*`` -> ``controller`` ``eta.*``, ``nu.*``;
- ``mission`` ``eta_d.*``, ``eta_d_dot.*``, ``eta_d_ddot.*`` -> ``controller``;
- ``controller`` ``tau.*`` -> ``plant`` ``tau.*``;
- ``mission`` ``current.speed``, ``current.direction`` -> ``plant``.

(a ``[plant.variables]`` mapping renames the plant's side). The scenario's values are bound
in the SSD (``ssd:ParameterBindings`` with an inline ``ssv:ParameterSet`` per
component): the plant's start state ``eta0.*``, ``nu0.*`` (``[start]``, default on the path at
cruise) and its ``[plant.parameters]``; the controller's kind and options
(:func:`cosim.fmu_models.controller_parameters`); the mission's path and current
(:func:`cosim.fmu_models.mission_parameters`). Each value is written as the shortest decimal
that reads back to the same double. The ``ssd:DefaultExperiment`` has the start time 0, the
stop time of the scenario's duration, and the communication step h in the annotation OSP
libcosim reads (``com.opensimulationplatform``: ``osp:FixedStepAlgorithm baseStepSize``),
so ``CosimExecution.from_ssp_file`` needs no step size.

An SSP importer that steps all FMUs and then exchanges values (libcosim's fixed-step
algorithm) runs the scenario with ``coupling = "jacobi"``; see README "The experiment in
other tools".
"""

from __future__ import annotations

import argparse
import sys
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path
from typing import Any

from cosim.errors import CosimError, FMUError

__all__ = ["COMPONENTS", "PARAMETER_SET", "connections", "export_ssp", "system_structure"]

PROG = "auv-cosim export-ssp"
SSD = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSV = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
OSP = "http://opensimulationplatform.com/SSP/OSPAnnotations"
#: the name of every component's parameter set: one name, so that an importer that applies one
#: named set at initialization (Ecos: ``init(parameter_set="scenario")``) applies all three
PARAMETER_SET = "scenario"
#: the components of the package and their models (``cosim.fmu_path(model=...)``)
COMPONENTS = ("plant", "controller", "mission")

_E6 = ("x", "y", "z", "phi", "theta", "psi")
_N6 = ("u", "v", "w", "p", "q", "r")
_T6 = ("X", "Y", "Z", "K", "M", "N")


def connections(plant_names: dict[str, str] | None = None) -> list[tuple[str, str, str, str]]:
    """Return the closed loop's connections: (start element, its output, end element, input).

    ``plant_names`` maps this toolchain's plant signal names to the plant FMU's
    (``[plant.variables]``); unmapped names are the same.
    """
    name = (plant_names or {}).get
    out: list[tuple[str, str, str, str]] = []
    for signal in [f"eta.{n}" for n in _E6] + [f"nu.{n}" for n in _N6]:
        out.append(("plant", name(signal, signal), "controller", signal))
    for part in ("eta_d", "eta_d_dot", "eta_d_ddot"):
        out += [("mission", f"{part}.{n}", "controller", f"{part}.{n}") for n in _E6]
    out += [("controller", f"tau.{n}", "plant", name(f"tau.{n}", f"tau.{n}")) for n in _T6]
    for signal in ("current.speed", "current.direction"):
        out.append(("mission", signal, "plant", name(signal, signal)))
    return out


def _number(value: float) -> str:
    return repr(float(value))  # the shortest decimal that reads back to the same double


def _parameter_values(variables: dict[str, Any], values: dict[str, Any], fmu: str
                      ) -> list[tuple[str, str, str]]:
    """(name, SSV type, text) of each value, its type from the FMU's model description."""
    kinds = {"Real": "Real", "Float64": "Real", "Float32": "Real", "Integer": "Integer",
             "Int32": "Integer", "Int64": "Integer", "Boolean": "Boolean", "String": "String"}
    out = []
    for name, value in values.items():
        var = variables.get(name)
        if var is None or var.causality != "parameter":
            raise FMUError(f"{fmu} has no parameter {name!r}")
        kind = kinds.get(var.type)
        if kind is None:
            raise FMUError(f"parameter {name!r} of {fmu} is a {var.type}: SSP 1.0 binds "
                           "Real, Integer, Boolean and String values")
        if kind == "Real":
            text = _number(value)
        elif kind == "Integer":
            text = str(int(value))
        elif kind == "Boolean":
            text = "true" if value else "false"
        else:
            text = str(value)
        out.append((name, kind, text))
    return out


def system_structure(scenario: Any, fmus: dict[str, Path]) -> bytes:
    """Return the ``SystemStructure.ssd`` of a scenario whose FMUs are ``fmus`` (by component).

    The sources are ``resources/<file name>``.
    """
    from cosim.fmu_models import controller_parameters, mission_parameters
    from cosim.model_description import fmu_variables

    ET.register_namespace("ssd", SSD)
    ET.register_namespace("ssc", SSC)
    ET.register_namespace("ssv", SSV)
    ET.register_namespace("osp", OSP)
    d, c, v = (lambda tag: f"{{{SSD}}}{tag}"), (lambda tag: f"{{{SSC}}}{tag}"), \
        (lambda tag: f"{{{SSV}}}{tag}")
    variables = {comp: fmu_variables(path, key=f"{comp} FMU") for comp, path in fmus.items()}
    traj = scenario.trajectory.build()
    eta0, nu0 = traj.start_state()
    if scenario.start.eta0 is not None:
        eta0 = scenario.start.eta0
    if scenario.start.nu0 is not None:
        nu0 = scenario.start.nu0
    start_values = {f"eta0.{n}": float(x) for n, x in zip(_E6, eta0, strict=True)}
    start_values.update({f"nu0.{n}": float(x) for n, x in zip(_N6, nu0, strict=True)})
    mapped = dict(scenario.plant.variables).get  # a foreign plant's own names
    plant_values: dict[str, Any] = {mapped(n, n): x for n, x in start_values.items()}
    plant_values.update(scenario.plant.parameters)
    values = {
        "plant": plant_values,
        "controller": controller_parameters(scenario.controller.kind, scenario.controller.options),
        "mission": mission_parameters(scenario.trajectory, scenario.current),
    }
    links = connections(dict(scenario.plant.variables))
    ports: dict[str, dict[str, str]] = {comp: {} for comp in COMPONENTS}
    for start, output, end, inp in links:
        ports[start][output] = "output"
        ports[end][inp] = "input"
    # the controller's diagnostics too, so that an importer's observers and plots offer them
    for name, var in variables["controller"].items():
        if var.causality == "output":
            ports["controller"].setdefault(name, "output")

    root = ET.Element(d("SystemStructureDescription"), {"version": "1.0", "name": scenario.name})
    system = ET.SubElement(root, d("System"), {
        "name": scenario.name,
        "description": f"the closed loop of scenario {scenario.name}: plant, controller "
                       f"({scenario.controller.kind}), mission ({scenario.trajectory.kind} path)"})
    elements = ET.SubElement(system, d("Elements"))
    for comp in COMPONENTS:
        element = ET.SubElement(elements, d("Component"), {
            "name": comp, "type": "application/x-fmu-sharedlibrary",
            "source": f"resources/{fmus[comp].name}"})
        conns = ET.SubElement(element, d("Connectors"))
        for name, kind in ports[comp].items():
            var = variables[comp].get(name)
            if var is None:
                raise FMUError(f"{fmus[comp].name} has no variable {name!r} ({comp})")
            connector = ET.SubElement(conns, d("Connector"), {"name": name, "kind": kind})
            ET.SubElement(connector, c("Integer" if var.type in ("Integer", "Int32") else "Real"))
        bindings = ET.SubElement(element, d("ParameterBindings"))
        binding = ET.SubElement(bindings, d("ParameterBinding"))
        holder = ET.SubElement(binding, d("ParameterValues"))
        pset = ET.SubElement(holder, v("ParameterSet"), {"version": "1.0", "name": PARAMETER_SET})
        params = ET.SubElement(pset, v("Parameters"))
        for name, kind, text in _parameter_values(variables[comp], values[comp],
                                                  fmus[comp].name):
            param = ET.SubElement(params, v("Parameter"), {"name": name})
            ET.SubElement(param, v(kind), {"value": text})
    wires = ET.SubElement(system, d("Connections"))
    for start, output, end, inp in links:
        ET.SubElement(wires, d("Connection"), {"startElement": start, "startConnector": output,
                                               "endElement": end, "endConnector": inp})
    duration = scenario.n_steps * scenario.h
    experiment = ET.SubElement(root, d("DefaultExperiment"),
                               {"startTime": "0.0", "stopTime": _number(duration)})
    notes = ET.SubElement(experiment, d("Annotations"))
    note = ET.SubElement(notes, c("Annotation"), {"type": "com.opensimulationplatform"})
    algorithm = ET.SubElement(note, f"{{{OSP}}}Algorithm")
    ET.SubElement(algorithm, f"{{{OSP}}}FixedStepAlgorithm",
                  {"baseStepSize": _number(scenario.h)})
    ET.indent(root)
    return ET.tostring(root, encoding="utf-8", xml_declaration=True) + b"\n"


def export_ssp(scenario: Any, out: str | Path, fmi_version: str = "2.0") -> Path:
    """Write the SSP package of ``scenario`` to ``out`` and return its path.

    Raises
    ------
    FMUError
        An FMU is not found or lacks a variable the package binds or connects.
    """
    from cosim import fmu_path

    plant = scenario.plant.fmu
    fmus = {
        "plant": Path(plant) if plant is not None else fmu_path(fmi_version),
        "controller": fmu_path(fmi_version, model="controller"),
        "mission": fmu_path(fmi_version, model="mission"),
    }
    names = [p.name for p in fmus.values()]
    if len(set(names)) != len(names):
        raise FMUError(f"the package's FMUs need distinct file names, got {', '.join(names)}")
    ssd = system_structure(scenario, fmus)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.name + ".part")
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as archive:
        archive.writestr("SystemStructure.ssd", ssd)
        for path in fmus.values():  # an FMU is a zip already: stored as it is
            archive.write(path, f"resources/{path.name}", compress_type=zipfile.ZIP_STORED)
    tmp.replace(out)
    return out


class _InputError(CosimError, ValueError):
    pass


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Add the ``export-ssp`` command to the ``auv-cosim`` parser."""
    p = sub.add_parser(
        "export-ssp",
        help="write a scenario's closed loop (plant, controller, mission FMUs) as an SSP package",
        description="Write SCENARIO's whole experiment as an SSP 1.0 package: SystemStructure.ssd "
        "and the plant, controller and mission FMUs, connected by name, with the scenario's "
        "values bound and its duration and step as the default experiment.",
        epilog="example:\n  auv-cosim export-ssp results/scenarios/triangle_adaptive.toml "
        "--out triangle.ssp\n\nexit status: 0 written, 2 bad input (scenario, FMU)",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("scenario", metavar="SCENARIO.toml", help="scenario file (TOML)")
    p.add_argument("--out", metavar="EXPERIMENT.ssp", required=True, help="package to write")
    p.add_argument("--duration", metavar="S", type=float, help="stop time [s] (overrides)")
    p.add_argument("--fmi", choices=("2.0", "3.0"), default="2.0",
                   help="FMI version of the three FMUs (default 2.0)")
    p.set_defaults(func=_cmd)


def _cmd(args: argparse.Namespace) -> int:
    from cosim.scenario import load_scenario

    try:
        if not args.out.endswith(".ssp"):
            raise _InputError(f"--out: {args.out!r} must end in .ssp")
        scenario = load_scenario(args.scenario, duration=args.duration)
        path = export_ssp(scenario, args.out, args.fmi)
    except (CosimError, OSError) as exc:
        print(f"auv-cosim: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2
    print(f"wrote {path}")
    return 0
