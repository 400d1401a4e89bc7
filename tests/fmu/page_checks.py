"""Checks of an FMU's documentation/index.html that hold for every model of the project: the
parsers of its variable table, headings, links, ids and text, and the checks themselves (used by
tests/fmu/test_fmu_documentation.py for the plant's archives and
tests/models/test_model_documentation.py for the controller's and the mission's)."""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET
from html.parser import HTMLParser
from pathlib import Path

#: a file name in the text: a path of word characters, dots and slashes with one of these endings
FILE_NAME = re.compile(r"[\w./-]*\w\.(?:md|cpp|hpp|h|py|cmake|txt|xml|html|so|dll|json)\b")


class Tables(HTMLParser):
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


class Links(HTMLParser):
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


def read_page(fmu_dir: Path) -> tuple[Tables, Links]:
    """The parsed documentation/index.html of an extracted FMU."""
    path = fmu_dir / "documentation" / "index.html"
    assert path.is_file(), "the FMU has no documentation/index.html"
    text = path.read_text(encoding="utf-8")
    tables, links = Tables(), Links()
    tables.feed(text)
    links.feed(text)
    return tables, links


def variables_of(xml: Path) -> list[tuple[ET.Element, ET.Element]]:
    """(variable, element with type, unit and start) per variable in order, either version."""
    root = ET.parse(xml).getroot()
    if root.get("fmiVersion") == "2.0":
        return [(sv, sv[0]) for sv in root.find("ModelVariables")]
    return [(v, v) for v in root.find("ModelVariables")]


def check_variable_table(fmu_dir: Path, page: Tables) -> int:
    """Every variable of the XML has its row, in order, with its attributes; returns the count."""
    variables = variables_of(fmu_dir / "modelDescription.xml")
    assert len(page.rows) == len(variables)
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
        expected_start = typed.get("start")
        if typed.tag == "String" and typed.find("Start") is not None:  # FMI 3.0
            expected_start = typed.find("Start").get("value")
        if expected_start is None:
            assert start == "", name
        elif typed.tag in ("Real", "Float64"):
            assert math.isclose(float(start), float(expected_start), rel_tol=0, abs_tol=0), name
        else:
            assert start == expected_start, name
    return len(variables)


def check_links_resolve(fmu_dir: Path, links: Links) -> None:
    """Every href/src names an id of the page or a file of the archive; every id is unique."""
    assert links.links, "the page has no links at all"
    documentation = (fmu_dir / "documentation").resolve()
    for link in links.links:
        assert ":" not in link.split("/")[0], f"{link}: the page links outside the archive"
        path, _, fragment = link.partition("#")
        if not path:
            assert fragment in links.ids, f"{link}: no element of the page has that id"
            continue
        target = (documentation / path).resolve()
        assert target.is_relative_to(fmu_dir.resolve()), f"{link}: outside the archive"
        assert target.is_file(), f"{link}: the archive holds no such file"
    repeated = sorted({i for i in links.ids if links.ids.count(i) > 1})
    assert not repeated, f"ids used more than once: {repeated}"


def check_names_only_held_files(page_name: str, links: Links, held: set[str]) -> None:
    """Every file the text names is an entry of the archives in ``held`` (or its base name)."""
    named = set(FILE_NAME.findall("".join(links.text)))
    assert "modelDescription.xml" in named  # the pattern finds file names at all
    basenames = {n.rsplit("/", 1)[-1] for n in held}
    for name in sorted(named):
        found = (name in held or f"sources/{name}" in held or f"documentation/{name}" in held
                 or ("/" not in name and name in basenames))
        assert found, f"the {page_name} page names {name}, which its FMUs do not hold"


def foreign_functions(version: str, links: Links) -> list[str]:
    """The functions of the other FMI version the page names."""
    other = "fmi3" if version == "2.0" else "fmi2"
    return sorted(set(re.findall(rf"\b{other}[A-Z]\w*", "".join(links.text))))
