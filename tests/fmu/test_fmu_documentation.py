"""documentation/index.html of each FMU: every variable of its modelDescription.xml, and current.

Every test runs once per archive (fixture ``kind``). The page is written at build time from
fmu_src/README.md and the variable table that also writes modelDescription.xml. The checks: its
variable table has one row per variable of that XML (FMI 2.0 ScalarVariable, FMI 3.0 Float64 /
Boolean including the independent ``time``) with its value reference, name, type, causality,
variability, initial, unit, start and description; the README's model sections are on it (the FMI
3.0 page also the section on the twin); and the FMU under test carries the same page as a build of
the current tree (``test_build``), so an FMU built from an older README or table fails.
"""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET
from html.parser import HTMLParser
from pathlib import Path

import pytest
from native_build import FmuKind

README = Path(__file__).resolve().parents[2] / "fmu_src" / "README.md"
SECTIONS = ("Equations", "Default vehicle: NPS AUV II", "Variables", "Capabilities",
            "Error behaviour")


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
        vr, name, type_name, causality, variability, initial, unit, start, description = row
        assert (int(vr), name, type_name) == (int(sv.get("valueReference")), sv.get("name"),
                                              typed.tag)
        assert causality == sv.get("causality", "local"), name
        assert variability == sv.get("variability", "continuous"), name
        assert initial == (sv.get("initial") or ""), name
        assert description == sv.get("description"), name
        expected_unit = typed.get("unit") or ""
        if typed.get("displayUnit"):
            expected_unit += f" (display {typed.get('displayUnit')})"
        assert unit == expected_unit, name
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
    for developer_section in ("Build", "Tests", "Architecture"):
        assert developer_section not in page.headings


def test_documentation_is_current(kind: FmuKind, kind_fmu_dir: Path, test_build: Path) -> None:
    shipped = (kind_fmu_dir / "documentation" / "index.html").read_bytes()
    current = (test_build / f"index{kind.suffix}.html").read_bytes()
    assert shipped == current, (
        "documentation/index.html of the FMU under test differs from a build of the current "
        "fmu_src/ (README.md or the variable table changed): rebuild the FMU (pip install .)")
