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
  FMU built from an older README or table fails.

The tool itself (on a scratch README): links it cannot resolve become their text, ``--link``
aliases and ``--document`` files (the hook for more pages, e.g. platforms.html) are linked,
version subsections appear on their version's page only, repeated headings get unique ids, and a
missing section stops it with a message naming the section.
"""

from __future__ import annotations

import math
import re
import subprocess
import sys
import xml.etree.ElementTree as ET
import zipfile
from html.parser import HTMLParser
from pathlib import Path

import pytest
from native_build import FMU_KINDS, SOURCE, FmuKind

README = SOURCE / "README.md"
TOOL = SOURCE / "tools" / "documentation.py"
SECTIONS = ("Equations", "Default vehicle: NPS AUV II", "Variables", "Capabilities",
            "Error behaviour", "Step limits")
#: a file name in the text: a path of word characters, dots and slashes with one of these endings
FILE_NAME = re.compile(r"[\w./-]*\w\.(?:md|cpp|hpp|h|py|cmake|txt|xml|html|so|dll|json)\b")


class _Tables(HTMLParser):
    """Rows (lists of cell texts) of the table of class "variables", and every heading's text."""

    def __init__(self) -> None:
        super().__init__()
        self.rows: list[list[str]] = []
        self.headings: list[str] = []
        self._in_table = False
        self._row: list[str] | None = None
        self._cell: list[str] | None = None
        self._heading: list[str] | None = None

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        if tag == "table" and ("class", "variables") in attrs:
            self._in_table = True
        elif self._in_table and tag == "tr":
            self._row = []
        elif self._row is not None and tag == "td":
            self._cell = []
        elif re.fullmatch(r"h[1-6]", tag):
            self._heading = []

    def handle_endtag(self, tag: str) -> None:
        if tag == "table":
            self._in_table = False
        elif tag == "tr" and self._row is not None:
            if self._row:
                self.rows.append(self._row)
            self._row = None
        elif tag == "td" and self._cell is not None and self._row is not None:
            self._row.append("".join(self._cell).strip())
            self._cell = None
        elif re.fullmatch(r"h[1-6]", tag) and self._heading is not None:
            self.headings.append("".join(self._heading).strip())
            self._heading = None

    def handle_data(self, data: str) -> None:
        if self._cell is not None:
            self._cell.append(data)
        if self._heading is not None:
            self._heading.append(data)


@pytest.fixture(scope="session")
def page(kind_fmu_dir: Path) -> _Tables:
    path = kind_fmu_dir / "documentation" / "index.html"
    assert path.is_file(), "the FMU has no documentation/index.html"
    parser = _Tables()
    parser.feed(path.read_text(encoding="utf-8"))
    return parser


class _Links(HTMLParser):
    """Every href/src, every id, and the text outside tags of a page."""

    def __init__(self) -> None:
        super().__init__()
        self.links: list[str] = []
        self.ids: list[str] = []
        self.text: list[str] = []

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        for key, value in attrs:
            if key in ("href", "src") and value is not None:
                self.links.append(value)
            elif key == "id" and value is not None:
                self.ids.append(value)

    def handle_data(self, data: str) -> None:
        self.text.append(data)


@pytest.fixture(scope="session")
def links(kind_fmu_dir: Path) -> _Links:
    parser = _Links()
    parser.feed((kind_fmu_dir / "documentation" / "index.html").read_text(encoding="utf-8"))
    return parser


def _variables(xml: Path) -> list[tuple[ET.Element, ET.Element]]:
    """(variable, element with type, unit and start) per variable in order, either version."""
    root = ET.parse(xml).getroot()
    if root.get("fmiVersion") == "2.0":
        return [(sv, sv[0]) for sv in root.find("ModelVariables")]
    return [(v, v) for v in root.find("ModelVariables")]


def test_every_variable_of_the_xml_is_documented(kind: FmuKind, kind_fmu_dir: Path,
                                                 page: _Tables) -> None:
    variables = _variables(kind_fmu_dir / "modelDescription.xml")
    assert len(page.rows) == len(variables) == (112 if kind.version == "2.0" else 113)
    for (sv, typed), row in zip(variables, page.rows, strict=True):
        vr, name, type_name, causality, variability, initial, unit, low, high, start, text = row
        assert (int(vr), name, type_name) == (int(sv.get("valueReference")), sv.get("name"),
                                              typed.tag)
        assert causality == sv.get("causality", "local"), name
        assert variability == sv.get("variability", "continuous"), name
        assert initial == (sv.get("initial") or ""), name
        assert text == sv.get("description"), name
        expected_unit = typed.get("unit") or ""
        if typed.get("displayUnit"):
            expected_unit += f" (display {typed.get('displayUnit')})"
        assert unit == expected_unit, name
        assert (low, high) == (typed.get("min") or "", typed.get("max") or ""), name
        if typed.get("start") is None:
            assert start == "", name
        elif typed.tag == "Boolean":
            assert start == typed.get("start"), name
        else:
            assert math.isclose(float(start), float(typed.get("start")), rel_tol=0, abs_tol=0), name
    if kind.version == "3.0":
        assert page.rows[0][:5] == ["112", "time", "Float64", "independent", "continuous"]


def test_the_readme_model_sections_are_on_the_page(kind: FmuKind, page: _Tables) -> None:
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


def test_every_link_resolves_inside_the_archive(kind_fmu_dir: Path, links: _Links) -> None:
    assert links.links, "the page has no links at all"
    documentation = (kind_fmu_dir / "documentation").resolve()
    for link in links.links:
        assert ":" not in link.split("/")[0], f"{link}: the page links outside the archive"
        path, _, fragment = link.partition("#")
        if not path:
            assert fragment in links.ids, f"{link}: no element of the page has that id"
            continue
        target = (documentation / path).resolve()
        assert target.is_relative_to(kind_fmu_dir.resolve()), f"{link}: outside the archive"
        assert target.is_file(), f"{link}: the archive holds no such file"


def test_ids_are_unique(links: _Links) -> None:
    repeated = sorted({i for i in links.ids if links.ids.count(i) > 1})
    assert not repeated, f"ids used more than once: {repeated}"


@pytest.fixture(scope="session")
def files_of_both_archives(fmu_file: Path, fmu3_file: Path, exported_dir: Path) -> set[str]:
    """Every entry of the two archives the page describes (the top names both), as installed and
    as exported for every platform (the page names the binaries only the export holds)."""
    names: set[str] = set()
    for path in (fmu_file, fmu3_file, exported_dir / fmu_file.name, exported_dir / fmu3_file.name):
        with zipfile.ZipFile(path) as z:
            names.update(n for n in z.namelist() if not n.endswith("/"))
    return names


def test_page_names_only_files_the_fmus_hold(kind: FmuKind, links: _Links,
                                             files_of_both_archives: set[str]) -> None:
    text = "".join(links.text)
    named = set(FILE_NAME.findall(text))
    assert "modelDescription.xml" in named  # the pattern finds file names at all
    held = files_of_both_archives
    basenames = {n.rsplit("/", 1)[-1] for n in held}
    for name in sorted(named):
        found = (name in held or f"sources/{name}" in held or f"documentation/{name}" in held
                 or ("/" not in name and name in basenames))
        assert found, f"the {kind.file_name} page names {name}, which neither FMU holds"


def test_page_names_the_functions_of_its_own_fmi_version(kind: FmuKind, links: _Links) -> None:
    text = "".join(links.text)
    other = "fmi3" if kind.version == "2.0" else "fmi2"
    foreign = sorted(set(re.findall(rf"\b{other}[A-Z]\w*", text)))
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
    parser = _Links()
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
