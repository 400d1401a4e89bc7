"""documentation/index.html of each FMU: every variable of its XML, links that resolve, current.

Every test runs once per archive (fixture ``kind``). The page is written at build time by
fmu_src/tools/documentation.py (markdown-it-py) from fmu_src/README.md and the modelDescription.xml
written from the variable table. The checks on the shipped page:

- its variable table has one row per variable of that XML (FMI 2.0 ScalarVariable, FMI 3.0
  Float64 / Boolean including the independent ``time``) with its value reference, name, type,
  causality, variability, initial, unit, declared min and max, start and description;
- the README's sections for a user of the FMU are on it (the FMI 3.0 page also the section on the
  twin), the developers' sections are not;
- every link (``href``, ``src``) resolves inside the archive: a ``#fragment`` names an id of the
  page, a path names a file of the archive (relative to documentation/); every id is unique;
- every file the text names (``*.xml``, ``*.hpp``, ``*.so`` ...) is one the FMU archives hold (no
  ``plant.md``, no ``VARIABLES.md``), and the FMI 3.0 page names no fmi2 function, the FMI 2.0
  page no fmi3 function;
- the FMU under test carries the same page as a build of the current tree (``test_build``), so an
  FMU built from an older README or table fails; so do the controller's and the mission's
  installed archives (their other page checks are tests/models/test_model_documentation.py).

The tool itself (on a scratch README): links it cannot resolve become their text, ``--link``
aliases and ``--document`` files (the hook for more pages, e.g. platforms.html) are linked,
version subsections appear on their version's page only, repeated headings get unique ids, and a
missing section stops it with a message naming the section.
"""

from __future__ import annotations

import re
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from native_build import FMU_KINDS, SOURCE, FmuKind
from page_checks import (
    Links,
    Tables,
    check_links_resolve,
    check_names_only_held_files,
    check_variable_table,
    foreign_functions,
    read_page,
)

README = SOURCE / "README.md"
TOOL = SOURCE / "tools" / "documentation.py"
SECTIONS = ("Equations", "Default vehicle: NPS AUV II", "Variables", "Capabilities",
            "Error behaviour", "Step limits")
@pytest.fixture(scope="session")
def page(kind_fmu_dir: Path) -> Tables:
    return read_page(kind_fmu_dir)[0]


@pytest.fixture(scope="session")
def links(kind_fmu_dir: Path) -> Links:
    return read_page(kind_fmu_dir)[1]


def test_every_variable_of_the_xml_is_documented(kind: FmuKind, kind_fmu_dir: Path,
                                                 page: Tables) -> None:
    assert check_variable_table(kind_fmu_dir, page) == (112 if kind.version == "2.0" else 113)
    if kind.version == "3.0":
        assert page.rows[0][:5] == ["112", "time", "Float64", "independent", "continuous"]


def test_the_readme_model_sections_are_on_the_page(kind: FmuKind, page: Tables) -> None:
    readme = README.read_text(encoding="utf-8")
    title = readme.splitlines()[0].lstrip("# ").strip()
    assert title in page.headings
    for section in (*SECTIONS, *(["FMI 3.0 twin"] if kind.version == "3.0" else [])):
        assert f"## {section}" in readme.splitlines(), f"fmu_src/README.md lost '## {section}'"
        assert section in page.headings, section
    assert "Variable table" in page.headings
    if kind.version == "2.0":
        assert "FMI 3.0 twin" not in page.headings
    for developer_section in ("Build", "Tests", "Architecture", "Performance"):
        assert developer_section not in page.headings


def test_documentation_is_current(kind: FmuKind, kind_fmu_dir: Path, test_build: Path) -> None:
    shipped = (kind_fmu_dir / "documentation" / "index.html").read_bytes()
    current = (test_build / f"index{kind.suffix}.html").read_bytes()
    assert shipped == current, (
        "documentation/index.html of the FMU under test differs from a build of the current "
        "fmu_src/ (README.md or the variable table changed): rebuild the FMU (pip install .)")


@pytest.mark.parametrize("model", ["controller", "mission"])
@pytest.mark.parametrize("version", sorted(FMU_KINDS))
def test_the_other_models_pages_are_current(model: str, version: str, test_build: Path) -> None:
    from cosim import fmu_path

    identifier = {"controller": "AUVController", "mission": "AUVMission"}[model]
    with zipfile.ZipFile(fmu_path(version, model=model)) as z:
        shipped = z.read("documentation/index.html")
    suffix = f"-{identifier}" + ("" if version == "2.0" else "-fmi3")
    assert shipped == (test_build / f"index{suffix}.html").read_bytes(), (
        f"documentation/index.html of {identifier} differs from a build of the current fmu_src/: "
        "rebuild the FMUs (pip install .)")


def test_every_link_resolves_inside_the_archive_and_ids_are_unique(kind_fmu_dir: Path,
                                                                   links: Links) -> None:
    check_links_resolve(kind_fmu_dir, links)


@pytest.fixture(scope="session")
def files_of_both_archives(fmu_file: Path, fmu3_file: Path, exported_dir: Path) -> set[str]:
    """Every entry of the two archives the page describes (the top names both), as installed and
    as exported for every platform (the page names the binaries only the export holds)."""
    names: set[str] = set()
    for path in (fmu_file, fmu3_file, exported_dir / fmu_file.name, exported_dir / fmu3_file.name):
        with zipfile.ZipFile(path) as z:
            names.update(n for n in z.namelist() if not n.endswith("/"))
    return names


def test_page_names_only_files_the_fmus_hold(kind: FmuKind, links: Links,
                                             files_of_both_archives: set[str]) -> None:
    check_names_only_held_files(kind.file_name, links, files_of_both_archives)


def test_page_names_the_functions_of_its_own_fmi_version(kind: FmuKind, links: Links) -> None:
    text = "".join(links.text)
    foreign = foreign_functions(kind.version, links)
    assert not foreign, f"the FMI {kind.version} page names {foreign}"
    functions = (("fmi2Instantiate", "fmi2SetupExperiment") if kind.version == "2.0"
                 else ("fmi3InstantiateCoSimulation", "fmi3DoStep"))
    for function in functions:
        assert re.search(rf"\b{function}\b", text), f"{function} is not on the page"


# ---- the tool on a scratch README -------------------------------------------------------------

SCRATCH = """\
# Scratch model

Top with a [link to a repository file](../docs/plan.md), an [alias](TABLE.md), a
[missing section](#nowhere), a [section on the page](#details-1) and [the web](https://fmi-standard.org).

## Details

First.

### FMI 2.0 only

Text of the FMI 2.0 page.

### FMI 3.0 only

Text of the FMI 3.0 page.

### Shared again

Both pages.

## Details

A second section of the same title.

## Left out

Not on the page.
"""


def _run_tool(tmp_path: Path, xml: Path, *options: str) -> subprocess.CompletedProcess[str]:
    readme = tmp_path / "README.md"
    readme.write_text(SCRATCH, encoding="utf-8")
    return subprocess.run([sys.executable, str(TOOL), str(xml), str(readme),
                           str(tmp_path / "index.html"), *options],
                          capture_output=True, text=True, timeout=60)


@pytest.mark.parametrize("version", sorted(FMU_KINDS))
def test_tool_links_checks_versions_and_ids(version: str, tmp_path: Path,
                                            test_build: Path) -> None:
    kind = FMU_KINDS[version]
    xml = test_build / f"modelDescription{kind.suffix}.xml"
    proc = _run_tool(tmp_path, xml, "--section", "Details", "--link", "TABLE.md=#variable-table",
                     "--document", "platforms.html=Platforms")
    assert proc.returncode == 0, proc.stderr
    page = (tmp_path / "index.html").read_text(encoding="utf-8")
    parser = Links()
    parser.feed(page)
    assert "link to a repository file" in page and "../docs/plan.md" not in page
    assert "missing section" in page and "#nowhere" not in page
    assert '<a href="#variable-table">alias</a>' in page
    assert '<a href="#details-1">section on the page</a>' in page
    assert '<a href="https://fmi-standard.org">the web</a>' in page
    assert '<a href="platforms.html">Platforms</a>' in page  # the hook for more documents
    assert "Not on the page" not in page
    assert ("Text of the FMI 2.0 page" in page) == (version == "2.0")
    assert ("Text of the FMI 3.0 page" in page) == (version == "3.0")
    assert "Both pages" in page
    assert len(parser.ids) == len(set(parser.ids))
    assert {"details", "details-1", "variable-table"} <= set(parser.ids)


def test_tool_names_a_missing_section(tmp_path: Path, test_build: Path) -> None:
    proc = _run_tool(tmp_path, test_build / "modelDescription.xml", "--section", "Equations")
    assert proc.returncode != 0
    assert "no section '## Equations'" in proc.stderr
    assert "Traceback" not in proc.stderr
