"""documentation/index.html of the controller's and the mission's archives, by the plant's rules.

The page is written at build time by fmu_src/tools/documentation.py (markdown-it-py) from the
model's README (fmu_src/controller/README.md, fmu_src/mission/README.md) and its
modelDescription.xml, as the plant's is. On each of the four archives (``tests/fmu/page_checks.py``
holds the checks every model's page passes):

- its variable table has one row per variable of the XML, in order, with value reference, name,
  type (Integer/Int32 and String too), causality, variability, initial, unit, declared min and
  max, start (an FMI 3.0 String's ``<Start>`` element) and description;
- the README's sections for a user of the FMU are on it (the FMI 3.0 page also its section on
  FMI 3.0), the developers' sections (Agreement: tests and speed) are not;
- every link resolves inside the archive (a ``#fragment`` of the page, a file of documentation/),
  every id is unique, every file the text names is one the model's two archives hold, and the page
  names no function of the other FMI version.

That each shipped page is the one a build of the current tree writes is checked with the plant's
(``tests/fmu/test_fmu_documentation.py``, which has that build).
"""

from __future__ import annotations

import zipfile

import pytest
from fmpy import read_model_description
from model_harness import model_fmu
from native_build import SOURCE
from page_checks import (
    check_links_resolve,
    check_names_only_held_files,
    check_variable_table,
    foreign_functions,
    read_page,
)

README = {"controller": SOURCE / "controller" / "README.md",
          "mission": SOURCE / "mission" / "README.md"}
SECTIONS = ("FMU interface", "Parameters", "Error behaviour")
COUNT = {"controller": 160, "mission": 41}  # variables of the FMI 2.0 XML (FMI 3.0: + time)


@pytest.mark.parametrize("which", ["controller", "mission"])
def test_every_variable_of_the_xml_is_documented(extracted, version, which) -> None:
    folder = extracted(which, version)
    page, _ = read_page(folder)
    assert check_variable_table(folder, page) == COUNT[which] + (version == "3.0")
    if version == "3.0":
        assert page.rows[0][1:5] == ["time", "Float64", "independent", "continuous"]
    types = {row[2] for row in page.rows}
    assert {"String", "Integer" if version == "2.0" else "Int32"} <= types
    token = read_model_description(str(folder)).guid
    assert token in "".join(read_page(folder)[1].text)  # the GUID / instantiationToken


@pytest.mark.parametrize("which", ["controller", "mission"])
def test_the_readme_sections_for_a_user_are_on_the_page(extracted, version, which) -> None:
    page, _ = read_page(extracted(which, version))
    lines = README[which].read_text(encoding="utf-8").splitlines()
    assert lines[0].lstrip("# ").strip() in page.headings
    for section in (*SECTIONS, *(["FMI 3.0"] if version == "3.0" else [])):
        assert f"## {section}" in lines, f"{README[which]} lost '## {section}'"
        assert section in page.headings, section
    assert ("FMI 3.0" in page.headings) == (version == "3.0")
    assert "Agreement" not in page.headings and "Variable table" in page.headings


@pytest.mark.parametrize("which", ["controller", "mission"])
def test_links_ids_and_named_files_stay_inside_the_archives(extracted, version, which) -> None:
    folder = extracted(which, version)
    _, links = read_page(folder)
    check_links_resolve(folder, links)
    held: set[str] = set()
    for v in ("2.0", "3.0"):
        with zipfile.ZipFile(model_fmu(which, v)) as z:
            held.update(n for n in z.namelist() if not n.endswith("/"))
    check_names_only_held_files(f"{which} FMI {version}", links, held)
    assert not foreign_functions(version, links)
