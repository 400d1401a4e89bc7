"""One new output is one line in the layout and one in the table: nothing renumbered by hand.

The value references of fmu_src/auv6dof follow from the order of one enum (``variables.hpp``) that
the table builder (``variables.cpp``) and the binding (``plant_slave.cpp``) both use. On a scratch
copy of fmu_src/, this test adds an output block right after ``nu_dot`` (one enum line, one
``b.output`` line, nothing else), builds the FMI 2.0 FMU and its native harness there and checks:

- modelDescription.xml lists the new output at its place, every later variable keeps its name,
  attributes and order with its value reference one higher, and ``<Outputs>`` lists the outputs
  in table order with the new one after ``nu_dot.r`` (what an importer taking the output names from
  the XML sees);
- the binding compiles unchanged (its references are the enum's names) and the native harness,
  which reads the references from the XML by name, passes every check on the scratch FMU.
"""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest
from fmpy import read_model_description
from native_build import SOURCE, build, configure

pytestmark = pytest.mark.slow

NEW = "speed_over_ground"
LAYOUT_ANCHOR = "    FMICORE_BLOCK(nu_dot, 6),"


def _scratch_source(folder: Path) -> Path:
    source = folder / "fmu_src"
    shutil.copytree(SOURCE, source, ignore=shutil.ignore_patterns("build*"))
    layout = source / "auv6dof" / "variables.hpp"
    text = layout.read_text()
    line = next(ln for ln in text.splitlines(keepends=True) if ln.startswith(LAYOUT_ANCHOR))
    layout.write_text(text.replace(line, line + f"    {NEW},\n", 1))
    table = source / "auv6dof" / "variables.cpp"
    text = table.read_text()
    # the new output goes before the first parameter block, where the layout puts it
    match = re.search(r"\n(    for \(int i = 0; i < 6; \+\+i\)\n        b\.param\(vr::eta0)", text)
    assert match, "variables.cpp: the eta0 parameter block moved; update this test's anchor"
    addition = (f'\n    b.output(vr::{NEW}, "{NEW}", "m/s", '
                '"horizontal speed over ground (scratch)");')
    table.write_text(text[:match.start()] + addition + text[match.start():])
    return source


@pytest.fixture(scope="module")
def scratch_build(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("scratch_table")
    source = _scratch_source(folder)
    out = folder / "build"
    configure(out, "-DAUV_WERROR=ON", "-DAUV_BUILD_TESTS=ON", "-DAUV_FMU_WIN64=OFF", source=source)
    build(out, "fmi2_harness")
    return out


def test_new_output_shifts_later_references_and_nothing_else(scratch_build: Path,
                                                              test_build: Path) -> None:
    before = read_model_description(str(test_build / "modelDescription.xml"))
    after = read_model_description(str(scratch_build / "modelDescription.xml"))
    old = before.modelVariables
    new = after.modelVariables
    at = [v.name for v in old].index("nu_dot.r") + 1
    assert [v.name for v in new] == [v.name for v in old[:at]] + [NEW] + [v.name for v in old[at:]]
    added = new[at]
    assert (added.valueReference, added.causality, added.variability, added.unit) == (
        old[at].valueReference, "output", "continuous", "m/s")

    def attributes(v):
        return (v.name, v.type, v.causality, v.variability, v.initial, v.unit, v.start,
                v.description)

    for i, v in enumerate(old):
        w = new[i if i < at else i + 1]
        assert attributes(w) == attributes(v)
        assert w.valueReference == v.valueReference + (0 if i < at else 1), v.name
    outputs_before = [u.variable.name for u in before.outputs]
    assert [u.variable.name for u in after.outputs] == outputs_before + [NEW]
    assert after.guid != before.guid  # a different interface, a different GUID


def test_binding_and_harness_need_no_edit(scratch_build: Path) -> None:
    proc = subprocess.run([str(scratch_build / "fmi2_harness"), str(scratch_build / "AUV6DOF.so"),
                           str(scratch_build / "modelDescription.xml")],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0 and "0 failures" in proc.stdout, proc.stdout[-4000:]
