"""The archives of ``auv-cosim export-fmu --all-platforms``: what they hold and who accepts them.

Every test runs once per archive: the plant's, the controller's and the mission's, each of both
FMI versions (fixture ``model_kind``). Each must hold one binary per platform
folder of its FMI version (FMI 2.0: linux64, win64, win32, darwin64; FMI 3.0: the six platform
tuples) and otherwise exactly the files of the FMU ``pip install .`` made (``modelDescription.xml``,
``sources/``, ``documentation/``, byte for byte), plus ``documentation/platforms.html`` describing
each binary. FMPy's validator and ``fmutool -check`` (fmu-manipulation-toolbox) must accept them.
"""

from __future__ import annotations

import hashlib
import shutil
import subprocess
import sys
import zipfile
from html.parser import HTMLParser
from pathlib import Path

import pytest
from fmpy.validation import validate_fmu
from native_build import FmuKind

pytestmark = pytest.mark.slow


def test_archive_holds_every_platform(model_kind: FmuKind, model_exported_fmu: Path) -> None:
    kind, exported_fmu = model_kind, model_exported_fmu
    with zipfile.ZipFile(exported_fmu) as z:
        binaries = sorted(n for n in z.namelist() if n.startswith("binaries/"))
        infos = z.infolist()
    expected = sorted(f"binaries/{f}/{kind.binary_name(f)}" for f in kind.all_platforms)
    assert binaries == expected
    names = [i.filename for i in infos]
    assert names == sorted(names) and {i.date_time for i in infos} == {(1980, 1, 1, 0, 0, 0)}
    print(f"{exported_fmu.name}: {exported_fmu.stat().st_size} bytes, {len(names)} entries")


def test_same_description_sources_and_documentation_as_the_installed_fmu(
        model_exported_fmu: Path, model_installed_fmu: Path) -> None:
    with zipfile.ZipFile(model_exported_fmu) as a, zipfile.ZipFile(model_installed_fmu) as b:
        ours = {n for n in a.namelist() if not n.startswith("binaries/")}
        theirs = {n for n in b.namelist() if not n.startswith("binaries/")}
        assert ours == theirs
        differ = sorted(n for n in ours
                        if n != "documentation/platforms.html" and a.read(n) != b.read(n))
    assert differ == [], f"the exported and the installed FMU differ in {differ}"


class _Page(HTMLParser):
    """Collects the table's cells and checks that every opened element is closed."""

    VOID = {"meta", "br", "img", "link", "hr", "input"}

    def __init__(self) -> None:
        super().__init__()
        self.stack: list[str] = []
        self.rows: list[list[str]] = []
        self.text: list[str] = []
        self._cell: list[str] | None = None

    def handle_starttag(self, tag: str, attrs: list) -> None:
        if tag not in self.VOID:
            self.stack.append(tag)
        if tag == "tr":
            self.rows.append([])
        elif tag == "td":
            self._cell = []

    def handle_endtag(self, tag: str) -> None:
        assert self.stack and self.stack[-1] == tag, f"</{tag}> closes {self.stack[-1:]}"
        self.stack.pop()
        if tag == "td" and self._cell is not None:
            self.rows[-1].append("".join(self._cell).strip())
            self._cell = None

    def handle_data(self, data: str) -> None:
        self.text.append(data)
        if self._cell is not None:
            self._cell.append(data)


def test_platform_table_describes_every_binary(model_exported_fmu: Path) -> None:
    with zipfile.ZipFile(model_exported_fmu) as z:
        page = z.read("documentation/platforms.html").decode()
        digests = {n: hashlib.sha256(z.read(n)).hexdigest() for n in z.namelist()
                   if n.startswith("binaries/")}
        sizes = {n: z.getinfo(n).file_size for n in digests}
    assert page.startswith("<!DOCTYPE html>")
    parser = _Page()
    parser.feed(page)
    parser.close()
    assert parser.stack == [], f"unclosed elements {parser.stack}"
    rows = {r[0]: r for r in parser.rows if r}
    assert sorted(rows) == sorted(digests)
    for name, (_, platform, built_by, minimum, checked, size, sha) in rows.items():
        assert platform, name
        assert sha == digests[name] and int(size) == sizes[name], name
        assert built_by and minimum and checked, name
        toolchain = "MinGW-w64" if "/win" in name or "windows" in name else "zig"
        assert toolchain in built_by, (name, built_by)
        if "darwin" in name:
            assert "not run" in checked and "11.0" in checked
        if "linux" in name:
            assert "glibc 2.17" in minimum and "GLIBC_2.17" in checked
    text = " ".join(" ".join(parser.text).split())
    assert "The macOS binaries are cross-compiled and checked statically, not run" in text


def test_fmpy_validates_the_archive(model_exported_fmu: Path) -> None:
    problems = validate_fmu(str(model_exported_fmu))
    assert problems == [], problems


def test_fmutool_checks_the_archive(model_kind: FmuKind, model_exported_fmu: Path) -> None:
    kind = model_kind
    exe = shutil.which("fmutool") or str(Path(sys.executable).with_name("fmutool"))
    proc = subprocess.run([exe, "-input", str(model_exported_fmu), "-check"], capture_output=True,
                          text=True, timeout=300)
    output = proc.stdout + proc.stderr
    print(output)
    assert proc.returncode == 0, output
    # "LEVEL | message" lines; a clean check has only INFO (and DEBUG) lines
    levels = [line.split("|", 1)[0].strip() for line in output.splitlines() if "|" in line]
    assert levels and set(levels) <= {"INFO", "DEBUG"}, output
    assert f"compliant with FMI-{kind.version}" in output
    assert "No semantic error" in output
