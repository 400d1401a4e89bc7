"""What a plant FMU declares, read from its modelDescription.xml: its variables and FMI version.

Scenario validation (``[plant]`` names, the stability bound's mass matrix), studies (``*``
in parameter keys) and the channels of a run (the plant's outputs,
:func:`cosim.channels.output_signals`) all read the same description, parsed once per file
version.
"""

from __future__ import annotations

import functools
from pathlib import Path
from typing import Any

from cosim.errors import FMUError, ScenarioError

__all__ = ["INTEGER_TYPES", "REAL_TYPES", "fmi_version_of", "fmu_variables"]

#: fmpy's type names of real and integer variables in FMI 2.0 and FMI 3.0 model descriptions.
REAL_TYPES = ("Real", "Float64", "Float32")
INTEGER_TYPES = ("Integer", "Enumeration", "Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32",
                 "Int64", "UInt64")


@functools.lru_cache(maxsize=16)
def _describe(path: str, mtime_ns: int, size: int) -> dict[str, Any]:
    """Return the FMU's model variables by name (cached per file version)."""
    from fmpy import read_model_description

    try:
        md = read_model_description(path)
    except Exception as exc:  # fmpy raises bare Exception for bad archives
        raise ValueError(f"cannot read {Path(path).name}: {' '.join(str(exc).split())}") from None
    return {v.name: v for v in md.modelVariables}


def fmu_variables(path: str | Path, key: str = "plant.fmu") -> dict[str, Any]:
    """Return the model variables (fmpy objects) of the FMU at ``path`` by name, in XML order.

    Raises
    ------
    ScenarioError
        If the file is no readable FMU (the message starts with ``key``).
    """
    st = Path(path).stat()
    try:
        return _describe(str(path), st.st_mtime_ns, st.st_size)
    except ValueError as exc:
        raise ScenarioError(f"{key}: {exc}") from None


def fmi_version_of(path: str | Path) -> str:
    """Return the ``fmiVersion`` attribute of the FMU file's modelDescription.xml ("2.0", "3.0").

    Reads only the root element (the plant opens the archive right after).

    Raises
    ------
    FMUError
        If the file is no readable FMU archive.
    """
    import xml.etree.ElementTree as ET
    import zipfile

    try:
        with zipfile.ZipFile(path) as zf, zf.open("modelDescription.xml") as f:
            for _, elem in ET.iterparse(f, events=("start",)):
                return str(elem.get("fmiVersion", ""))
    except (OSError, KeyError, zipfile.BadZipFile, ET.ParseError) as exc:
        raise FMUError(f"cannot read {path}: {exc}") from exc
    raise FMUError(f"cannot read {path}: empty modelDescription.xml")
