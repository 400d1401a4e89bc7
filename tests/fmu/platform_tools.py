"""Helpers of the platform tests: read a binary as its loader would, and run it where it runs.

- ELF (Linux): pyelftools reads what auditwheel reads to judge a wheel's manylinux policy: the
  ``DT_NEEDED`` entries of the dynamic section and the symbol versions each needed library must
  provide (``.gnu.version_r``), and the exported dynamic symbols.
- PE (Windows): MinGW-w64's ``objdump -p`` / ``-f`` (format, import table, export name table).
- Mach-O (macOS): LLVM's ``llvm-objdump --macho``, ``llvm-nm`` and ``llvm-lipo`` (Debian
  ``llvm``; llvm-lipo lives in ``/usr/lib/llvm-<n>/bin``).
- Cross-compiled drivers: ``cross_compile`` builds ``fmu_src/tests/harness*.cpp`` or
  ``fmi_wire.cpp`` with the platform's Debian toolchain (not the toolchain that built the FMU);
  ``QEMU_AARCH64`` runs an aarch64 program on Debian's arm64 C library.
"""

from __future__ import annotations

import glob
import os
import re
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path

import fmpy
import pytest
from elftools.elf.dynamic import DynamicSection
from elftools.elf.elffile import ELFFile
from elftools.elf.gnuversions import GNUVerNeedSection
from native_build import SOURCE, run, tool

FMI_HEADERS = Path(fmpy.__file__).with_name("c-code")
#: The manylinux2014 baseline (CentOS 7): the newest glibc symbol version a Linux binary may need.
GLIBC_MAX = (2, 17)
#: What a Linux FMU binary may need: glibc's own libraries, nothing of a C++ runtime.
GLIBC_LIBRARIES = frozenset({"libc.so.6", "libm.so.6", "libdl.so.2", "libpthread.so.0",
                             "librt.so.1", "ld-linux-x86-64.so.2", "ld-linux-aarch64.so.1"})
AARCH64_SYSROOT = Path("/usr/aarch64-linux-gnu")  # Debian's libc6-arm64-cross
AARCH64_HINT = "apt-get install qemu-user g++-aarch64-linux-gnu libc6-arm64-cross"
MINGW_I686_HINT = "apt-get install g++-mingw-w64-i686-posix"
LLVM_HINT = "apt-get install llvm"


# ---------------------------------------------------------------------------------------- ELF


@dataclass(frozen=True)
class ElfInfo:
    """What the dynamic loader needs of an ELF shared library and what it exports."""

    machine: str                            #: e_machine, e.g. EM_X86_64, EM_AARCH64
    needed: tuple[str, ...]                 #: DT_NEEDED, in order
    versions: dict[str, frozenset[str]]     #: needed library -> symbol versions (GLIBC_2.14, ...)
    exported: dict[str, str]                #: defined global dynamic symbol -> its type (STT_FUNC)

    def glibc_versions(self) -> list[tuple[int, ...]]:
        """Every GLIBC_x.y[.z] version needed, as tuples, sorted."""
        found = {tuple(int(p) for p in m.group(1).split("."))
                 for names in self.versions.values() for name in names
                 if (m := re.fullmatch(r"GLIBC_(\d+(?:\.\d+)+)", name))}
        return sorted(found)


def elf_info(path: Path) -> ElfInfo:
    with path.open("rb") as f:
        elf = ELFFile(f)
        needed: list[str] = []
        for section in elf.iter_sections():
            if isinstance(section, DynamicSection):
                needed += [tag.needed for tag in section.iter_tags("DT_NEEDED")]
        versions: dict[str, set[str]] = {}
        for section in elf.iter_sections():
            if isinstance(section, GNUVerNeedSection):
                for verneed, auxiliaries in section.iter_versions():
                    versions.setdefault(verneed.name, set()).update(a.name for a in auxiliaries)
        exported = {}
        dynsym = elf.get_section_by_name(".dynsym")
        for sym in dynsym.iter_symbols() if dynsym is not None else []:
            if (sym["st_shndx"] != "SHN_UNDEF" and sym.name
                    and sym["st_info"]["bind"] in ("STB_GLOBAL", "STB_WEAK")
                    and sym["st_other"]["visibility"] in ("STV_DEFAULT", "STV_PROTECTED")):
                exported[sym.name] = sym["st_info"]["type"]
        return ElfInfo(elf["e_machine"], tuple(needed),
                       {k: frozenset(v) for k, v in versions.items()}, exported)


# ----------------------------------------------------------------------------------------- PE


def pe_format(objdump: str, dll: Path) -> str:
    """``file format ...`` of ``objdump -f``: pei-x86-64 or pei-i386."""
    out = run([objdump, "-f", str(dll)]).stdout
    m = re.search(r"file format (\S+)", out)
    assert m, out
    return m.group(1)


def pe_imports(objdump: str, dll: Path) -> list[str]:
    return re.findall(r"DLL Name: (\S+)", run([objdump, "-p", str(dll)]).stdout)


def pe_exports(objdump: str, dll: Path) -> list[str]:
    """The names of the export name table, as a loader's GetProcAddress sees them."""
    table = run([objdump, "-p", str(dll)]).stdout.split("[Ordinal/Name Pointer] Table", 1)
    assert len(table) == 2, "no export name table found"
    return re.findall(r"^\s*\[\s*\d+\]\s+(\S+)\s*$", table[1].split("\n\n", 1)[0], re.M)


# ------------------------------------------------------------------------------------- Mach-O


def llvm_tool(name: str) -> str:
    exe = shutil.which(name)
    if exe is None:
        candidates = sorted(glob.glob(f"/usr/lib/llvm-*/bin/{name}"))
        exe = candidates[-1] if candidates else None
    if exe is None:
        pytest.fail(f"{name} not found ({LLVM_HINT})")
    return exe


@dataclass(frozen=True)
class MachOInfo:
    """One architecture slice of a Mach-O dylib."""

    arch: str                      #: x86_64 or arm64
    file_type: str                 #: DYLIB
    minos: str                     #: LC_BUILD_VERSION minos, e.g. 11.0
    platform: str                  #: LC_BUILD_VERSION platform: macos
    dylibs: tuple[str, ...]        #: LC_LOAD_DYLIB (the id of the library itself left out)
    exported: frozenset[str]       #: the export trie (what dyld's dlsym finds), C names
    code_signature: bool           #: an LC_CODE_SIGNATURE (Apple silicon loads only signed code)


def macho_info(path: Path, arch: str) -> MachOInfo:
    objdump = llvm_tool("llvm-objdump")
    headers = run([objdump, "--macho", f"--arch={arch}", "--private-headers", str(path)]).stdout
    m = re.search(r"cmd LC_BUILD_VERSION.*?platform (\S+).*?minos (\S+)", headers, re.S)
    assert m, headers[:3000]
    file_type = re.search(r"MH_MAGIC_64\s+\S+\s+\S+\s+\S+\s+(\S+)", headers)
    dylibs = run([objdump, "--macho", f"--arch={arch}", "--dylibs-used", str(path)]).stdout
    own = re.findall(r"cmd LC_ID_DYLIB.*?name (\S+)", headers, re.S)
    used = tuple(line.split(" (")[0].strip() for line in dylibs.splitlines()[1:]
                 if line.strip() and line.split(" (")[0].strip() not in own)
    trie = run([objdump, "--macho", f"--arch={arch}", "--exports-trie", str(path)]).stdout
    exported = frozenset(line.split()[1] for line in trie.splitlines()
                         if re.match(r"^0x[0-9A-Fa-f]+\s+\S+", line))
    return MachOInfo(arch, file_type.group(1) if file_type else "?", m.group(2), m.group(1), used,
                     exported, "LC_CODE_SIGNATURE" in headers)


def lipo_archs(path: Path) -> list[str]:
    """The architectures ``llvm-lipo -info`` reports (a universal file's slices, or its one)."""
    out = run([llvm_tool("llvm-lipo"), "-info", str(path)]).stdout
    return out.rsplit(":", 1)[1].split()


# --------------------------------------------------------------------- cross-compiled drivers


def cross_compile(compiler: str, hint: str, source: str, out: Path, *flags: str) -> Path:
    """``fmu_src/tests/<source>`` compiled by ``compiler`` (C++17, -O2, warnings as errors)."""
    exe = tool(compiler, hint)
    run([exe, "-std=c++17", "-O2", "-Wall", "-Wextra", "-Wpedantic", "-Werror", f"-I{FMI_HEADERS}",
         str(SOURCE / "tests" / source), "-o", str(out), *flags])
    return out


def qemu_aarch64() -> list[str]:
    """The command prefix that runs an aarch64 Linux program here, on Debian's arm64 glibc."""
    exe = tool("qemu-aarch64", AARCH64_HINT)
    if not (AARCH64_SYSROOT / "lib" / "ld-linux-aarch64.so.1").exists():
        pytest.fail(f"no arm64 C library in {AARCH64_SYSROOT} ({AARCH64_HINT})")
    return [exe, "-L", str(AARCH64_SYSROOT)]


def run_driver(cmd: list[str], env: dict[str, str] | None = None,
               timeout: float = 900) -> subprocess.CompletedProcess[str]:
    """Run a harness; the result whatever its exit status (the caller asserts)."""
    return subprocess.run(cmd, capture_output=True, text=True, env=env or dict(os.environ),
                          timeout=timeout)
